# Strategy Three of the paper (Section 4.3, Fig. 8) built from the bulb's geometry: the
# top pass of Strategy Two, then the front arc of Strategy One where the pass ended.
#
# The top pass ends 0.5 m ahead of the tip at 1.5 m depth, which is where the front arc
# (defaults: ahead_m 0.5, standoff_m 0.43) begins, so no transit is inserted; the arc keeps
# the pass's -20 deg pitch (pitch_deg: keep, the default), as
# missions/paper/strategy3-concatenated does where the paper releases the pitch.
#
# Coverage, honestly: `odinc plan` reports 43.8 % of the bulb's 17.3 m^2 surface
# (hemisphere and cylinder side). The top pass sees the top strip and the arc the front
# of the nose and the top and bottom of the cylinder near it; neither sees the sides.
odinc: 1
name: bulb-strategy3-concatenated
description: Strategy Three - top pass then front arc of the pool-scale bulb, from its geometry
vehicle: odin
bulb: pool_scale
start:
  position_m: [0, 0, 1.5]
  attitude_deg: [0, 0, 0]
legs:
  - kind: top-pass
    name: top-pass
    from_m: 4.5
    to_m: -0.5
    duration_s: 30
  - kind: front-arc
    name: front-arc
    duration_s: 6.2
