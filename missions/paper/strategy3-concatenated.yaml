# Strategy Three of the paper (Section 4.3, Fig. 8, Table 5): Strategy Two, then
# Strategy One, concatenated through rest; eta_f = (-5, 0, 4, 0, -20, 0) in odinc.
#
# Where odinc differs from Table 5 and why:
# - The paper releases the pitch after the top pass and lets the righting arm bring the
#   vehicle upright during the semi-circle (Table 5 has M = 0 there). A released pitch is
#   not a planned motion, so odinc keeps the -20 deg attitude and its hold moment
#   (M = -2.91 N m) through the semi-circle, and flies the semi-circle in the earth frame
#   so that its geometry is still the vertical arc in front of the nose of Fig. 8.
# - Duration: odinc joins the legs plateau to plateau with one ramp (spec Section 4), so
#   the mission lasts 41.2 s of motion + 9 ramps = 49.3 s; the paper's Table 5 is
#   Table 4 and Table 3 pasted together with an extra 0.9 s (49.3 s). The semi-circle
#   lasts 6.2 s, read off Table 3 as in missions/paper/strategy1-semicircle.yaml.
# - Plateau values differ for the reasons given in the Strategy One and Two files.
odinc: 1
name: strategy3-concatenated
description: Strategy Three - top survey then front semi-circle (Table 5)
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
  - kind: parallel
    name: semicircle
    legs:
      - {kind: translate, name: heave, delta_m: [0, 0, 2.5], frame: earth, duration_s: 6.2}
      - kind: sequence
        name: surge-out-and-back
        legs:
          - {kind: translate, name: surge-out, delta_m: [-0.5, 0, 0], frame: earth, duration_s: 3.1}
          - {kind: translate, name: surge-back, delta_m: [0.5, 0, 0], frame: earth, duration_s: 3.1}
