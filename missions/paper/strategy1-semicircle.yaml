# Strategy One of the paper (Section 4.1, Fig. 5, Table 3): the semi-circle in front of
# the bulb's nose. A 2.5 m pure heave while surging -0.5 m and back, from
# eta_init = (0, 0, 1.5, 0, 0, 0) to eta_f = (0, 0, 4, 0, 0, 0).
#
# The paper lasts 10.7 s with five plateaus, i.e. 10.7 - 6 x 0.9 = 5.3 s of motion; this
# file uses the same 5.3 s and gets five plateaus too (the surge-out and surge-back
# drives switch once each, the heave drive once, and the surge reverses at 2.65 s).
#
# Where odinc differs from Table 3 and why: the paper's values come from drag
# coefficients and time laws it does not publish ([Smith 2008]); odinc uses Table 1,
# D = 231 kg/m on every axis and the cubic law, so the plateau values and switching times
# differ (Table 3 switches at 1.9/3.1/3.8/4.1 s of motion, odinc at the drive roots).
# odinc also compensates ODIN's 1.3 N net buoyancy (restoring: compensate), which the
# paper's Table 3 does not show.
odinc: 1
name: strategy1-semicircle
description: Strategy One - semi-circle in front of the bulb (Table 3)
vehicle: odin
start:
  position_m: [0, 0, 1.5]
  attitude_deg: [0, 0, 0]
restoring: compensate
profile: cubic
legs:
  - kind: parallel
    name: semicircle
    legs:
      - kind: translate
        name: heave
        delta_m: [0, 0, 2.5]
        duration_s: 5.3
      - kind: sequence
        name: surge-out-and-back
        legs:
          - {kind: translate, name: surge-out, delta_m: [-0.5, 0, 0], duration_s: 2.65}
          - {kind: translate, name: surge-back, delta_m: [0.5, 0, 0], duration_s: 2.65}
