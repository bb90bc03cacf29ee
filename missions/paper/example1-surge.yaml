# Example 1 of the paper (Section 3, Eqs. 16-19, Table 2): a 5 m pure surge in 30 s.
#
# Reproduces Table 2: knots 0, 0.9, 25.95, 26.85, 31.8, 32.7 s with X = 9.98 N, then
# -3.85 N (the paper rounds it to -3.84; the breakpoint is the root of Eq. 17 at
# 25.05 s).
#
# Eq. 17 is computed with m1 = 196 kg and without gravity or buoyancy, so this file
# does the same: mass 126 kg (126 + 70 added = 196 kg; Table 1 gives 123.8 kg, i.e.
# m1 = 193.8 kg, which moves the first plateau by about 0.01 N) and `restoring: ignore`.
# The drag is the paper's D1 = 231 kg/m (Example 1). The time law is the paper's
# tau(t) = t^2 (45 - t) / 2700, i.e. the cubic profile.
odinc: 1
name: example1-surge
description: Example 1 - 5 m pure surge in 30 s (Table 2)
vehicle:
  preset: odin
  mass_kg: 126.0        # Eq. 17 uses m1 = 196 kg = m + M_f^u
  weight_n: 1236.1      # m g for that mass; unused with restoring: ignore
start:
  position_m: [0, 0, 0]
  attitude_deg: [0, 0, 0]
restoring: ignore
profile: cubic
discretise:
  method: impulse       # the Eq. 18 means: reproduces the paper's Tables 2 and 4 (spec 4.7)
legs:
  - kind: translate
    name: surge-5m
    delta_m: [5, 0, 0]
    frame: body
    duration_s: 30
