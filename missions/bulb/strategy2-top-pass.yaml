# Strategy Two of the paper (Section 4.2, Fig. 7) built from the bulb's geometry: the
# pitched pass along the top of the pool-scale bulb as a `top-pass`.
#
# Pool bulb as placed by odinc/bulb.py (pool_scale_bulb): nose centre (-4, 0, 2.75),
# pointing towards -x, joining the hull at x = +1 m. The pass runs 0.43 m of hull gap
# above the top (standoff_m: 2.25 - 0.5 - 0.32 - 0.43 = 1.5 m depth), from station 4.5 m
# aft of the tip (x = 0, where eta_init is) to 0.5 m ahead of it (x = -5 m), the camera
# tilted 20 deg down at the bulb (the paper's pitch -20 deg). The vehicle is already at
# the start station, so the expansion is exactly the paper's: settle to -20 deg in 5 s
# (turn_s), then -5 m in the earth frame in 30 s (duration_s) -
# missions/paper/strategy2-top-survey.
odinc: 1
name: bulb-strategy2-top-pass
description: Strategy Two - the top pass of the pool-scale bulb, from its geometry
vehicle: odin
bulb: pool_scale
start:
  position_m: [0, 0, 1.5]
  attitude_deg: [0, 0, 0]
legs:
  - kind: top-pass
    from_m: 4.5
    to_m: -0.5
    tilt_deg: 20
    duration_s: 30
