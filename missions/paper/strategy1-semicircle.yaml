# Strategy One of the paper (Section 4.1, Fig. 5, Table 3): the semi-circle in front of
# the bulb's nose. A 2.5 m pure heave while surging -0.5 m and back, from
# eta_init = (0, 0, 1.5, 0, 0, 0) to eta_f = (0, 0, 4, 0, 0, 0).
#
# Duration: 6.2 s of motion, read off Table 3 itself. Its surge-out is the plateau
# -32.7 N held 0.9-2.8 s (1.9 s) and the plateau 30.99 N held 3.7-4.9 s (1.2 s): 3.1 s of
# motion for the surge-out, so 3.1 s back and 6.2 s for the whole parallel leg. The
# paper's "the duration of the motion is 10.7 seconds" is the length of its schedule, with
# its ramps (the Table's last knot). With 6.2 s, odinc's surge column is -32.27 / 30.77 N
# at knots 0.9 / 2.77 / 3.67 / 4.9 s: within 1.3 % of Table 3's -32.7 / 30.99 N and
# 0.03 s of its knots (a 6.19 s motion gives -32.37 / 30.87 N at 0.9 / 2.76 / 3.66 /
# 4.89 s: closer in the forces, farther in the knots; 6.2 s is what the table's own
# plateau lengths say). The earlier reading, 10.7 - 6 x 0.9 = 5.3 s, gives -44.16 /
# 42.11 N.
#
# The heave column (30.04 then -24.56 N) cannot be reproduced from Table 1 at either
# duration: odinc's heave plateaus are 78.8 / 92.4 / 49.7 / -4.3 / -46.4 N at 6.2 s
# (79.0 / 92.7 / 49.9 / -4.4 / -46.5 N at 6.19 s). The paper's values come from drag
# coefficients and time laws it does not publish ([Smith 2008]); odinc uses Table 1,
# D = 231 kg/m on every axis and the cubic law, and compensates ODIN's 1.3 N net buoyancy
# (restoring: compensate), which Table 3 does not show.
odinc: 1
name: strategy1-semicircle
description: Strategy One - semi-circle in front of the bulb (Table 3)
vehicle: odin
start:
  position_m: [0, 0, 1.5]
  attitude_deg: [0, 0, 0]
restoring: compensate
profile: cubic
discretise:
  method: impulse       # the Eq. 18 means: reproduces the paper's Tables 2 and 4 (spec 4.7)
legs:
  - kind: parallel
    name: semicircle
    legs:
      - kind: translate
        name: heave
        delta_m: [0, 0, 2.5]
        duration_s: 6.2
      - kind: sequence
        name: surge-out-and-back
        legs:
          - {kind: translate, name: surge-out, delta_m: [-0.5, 0, 0], duration_s: 3.1}
          - {kind: translate, name: surge-back, delta_m: [0.5, 0, 0], duration_s: 3.1}
