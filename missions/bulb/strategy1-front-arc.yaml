# Strategy One of the paper (Section 4.1, Fig. 5) built from the bulb's geometry: the
# semi-circle in front of the pool-scale bulb's nose as a `front-arc`.
#
# The pool bulb (Section 4: radius 0.5 m, cylinder 5 m) is moved so that its nose centre
# is 1.0 m ahead of eta_init = (0, 0, 1.5, 0, 0, 0) at 2.75 m depth (odinc/bulb.py,
# pool_scale_bulb: "for Strategy One flown alone from eta_init, move the nose to
# (1.0, 0, 2.75)"). The front arc's defaults then give exactly the paper's motion:
#   ends 0.5 m ahead of the tip (ahead_m), 0.43 m of hull gap above the top and below the
#   bottom (standoff_m): heights +-(0.5 + 0.32 + 0.43) = +-1.25 m about the axis, i.e. the
#   2.5 m heave from 1.5 m to 4.0 m depth; surge out 0.5 m (surge_m, away from the nose:
#   -x) and back. duration_s 6.2 is read off Table 3 (missions/paper/strategy1-semicircle.yaml).
# `odinc plan` shows the expansion: one parallel of an earth-frame heave [0, 0, 2.5] and a
# sequence [-0.5, 0, 0], [0.5, 0, 0] of 3.1 s each - missions/paper/strategy1-semicircle.
odinc: 1
name: bulb-strategy1-front-arc
description: Strategy One - the front arc of the pool-scale bulb, from its geometry
vehicle: odin
bulb:
  preset: pool_scale
  nose_m: [1.0, 0, 2.75]
start:
  position_m: [0, 0, 1.5]
  attitude_deg: [0, 0, 0]
legs:
  - kind: front-arc
    duration_s: 6.2
