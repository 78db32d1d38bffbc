# CC-vs-VC discrepancy map of the paper robot over actuation and tip load.
#
# Tip weight from 0 to 40 g along +y_w (gravity) at the end-effector tip, 40 mm feed.
# Both segments bend in the same direction (delta2 zipped with delta1); segment 2 at
# 0/30/60/90 deg, segment 1 from 0 to 120 deg along the row. 14,880 points.
# Stored: VC and CC tip positions, the discrepancy (tip distance, tip angle, max shape
# distance over 21 samples of normalised arc length), shapes, assumption-3 error.
#
#   vcmap run configs/studies/discrepancy.yaml -o discrepancy.h5
#   vcmap-plot map discrepancy.h5 tip_discrepancy --x delta1 --y theta1 --sel tip_force=0.392 --sel theta2=0.524
#   vcmap-plot map discrepancy.h5 tip_discrepancy --x tip_force --y theta1 --sel delta1=0 --sel theta2=0
name: paper robot CC-vs-VC discrepancy over actuation and tip weight
description: >-
  CC-vs-VC tip position/orientation/shape discrepancy of the paper robot for tip weights
  0-40 g along +y_w, 40 mm feed, over the bend of both segments.

conditions:
  feed: 40mm

axes:
  - {param: tip_force, linspace: [0g, 40g, 5], direction: [0, 1, 0]}
  - zip:
      - {param: delta1, linspace: [0deg, 345deg, 24]}
      - {param: delta2, linspace: [0deg, 345deg, 24]}
  - {param: theta2, values: [0deg, 30deg, 60deg, 90deg]}
  - {param: theta1, linspace: [0deg, 120deg, 31]}

outputs:
  solver: true
  tip: true
  shape: 21
  cc: true
  discrepancy: true
  assumption3: true
