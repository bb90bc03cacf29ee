# A complete survey of the full-size bulbous bow of the paper's Fig. 4 (Fig. 8, completed).
#
# The bulb is the full_scale preset (odinc/bulb.py): radius 2.5 m, cylinder 10 m, nose
# centre 3.0 m below the load water line, pointing towards -x (the hull at x = +10 m). Its
# top is only 0.5 m deep, too shallow for ODIN (0.64 m across) to pass above it, so
# `bulb-survey` replaces the top pass by two passes over the shoulders at the shallowest
# depth allowed, 0.42 m (bulb.min_depth_m default: ODIN's radius + the clearance margin).
# `odinc plan missions/bulb/full-survey.yaml` lists every leg it expands into:
#   top (starboard shoulder) -> starboard side transects, hull to tip -> front arc down
#   the nose -> bottom pass -> port side transects -> top (port shoulder).
# Speeds: every translation at a mean 0.25 m/s (peak 0.375 m/s on the cubic law), turns
# at 10 deg/s and at least 5 s: ODIN-like.
odinc: 1
name: full-survey
description: Complete survey of the full-size bulb (Fig. 4) with ODIN's forward camera
vehicle: odin
bulb: full_scale
start:
  position_m: [-6, 0, 1.5]    # 3.5 m ahead of the nose tip
  attitude_deg: [0, 0, 0]     # facing the bulb
legs:
  - kind: bulb-survey
    name: survey
