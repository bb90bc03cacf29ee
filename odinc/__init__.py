"""odinc: mission compiler for the ODIN autonomous underwater vehicle.

Implements Smith et al., "A Geometric Approach to Trajectory Design for an Autonomous
Underwater Vehicle: Surveying the Bulbous Bow of a Ship": kinematic motions along
decoupling vector fields (Eq. 14), their controls by inverse dynamics (Eq. 15), ODIN's
piecewise-constant upload schedule (Eq. 18), thruster allocation and simulation.
"""

__version__ = "0.1.0"
FORMAT_VERSION = 1
