# Strategy Two of the paper (Section 4.2, Fig. 7, Table 4): survey the top of the bulb.
# Settle at -20 deg pitch for 5 s (camera pointing down at the bulb), then -5 m in the
# earth frame in 30 s at that pitch and constant depth; eta_f = (-5, 0, 1.5, 0, -20, 0).
#
# Reproduces: the settle plateau is the restoring compensation at -20 deg pitch,
# (0.445, 0, 1.222, 0, -2.911, 0) = Table 4's (0.45, 0, 1.2, 0, -2.91, 0); knots at
# 0, 0.9, 5.9, 6.8 s; 8 knots in all.
#
# Where odinc differs from Table 4 and why: the translation's plateaus. odinc keeps the
# pitch moment M = -2.91 N m (as Table 4 does) and moves along earth x, so the body
# velocity points along (-cos 20, 0, +sin 20) = (-0.940, 0, 0.342): a surge and a heave part. With Table 1's
# masses and D = 231 kg/m on both axes odinc gets (-8.53, 0, 2.66, 0, -2.91, 0) then
# (3.87, 0, -0.39, 0, -2.91, 0) N; Table 4's (-10.7, 0, 7.6, ...) and (4.6, 0, 2.02, ...)
# come from drag values the paper does not publish. The drive switches at 24.74 s of the
# leg, not at Example 1's 25.05 s, because per-axis quadratic drag is not isotropic: along
# this direction it acts as D (cos^3 20 + sin^3 20) = 0.87 D. So odinc's knots are
# 31.54 / 32.44 s where Table 4 prints 31.9 / 32.8 s.
odinc: 1
name: strategy2-top-survey
description: Strategy Two - pitched horizontal survey of the top of the bulb (Table 4)
vehicle: odin
start:
  position_m: [0, 0, 1.5]
  attitude_deg: [0, 0, 0]
restoring: compensate
profile: cubic
discretise:
  method: impulse       # the Eq. 18 means: reproduces the paper's Tables 2 and 4 (spec 4.7)
legs:
  - kind: settle
    name: pitch-down
    attitude_deg: [0, -20, 0]
    duration_s: 5
  - kind: translate
    name: top-pass
    delta_m: [-5, 0, 0]
    frame: earth
    duration_s: 30
