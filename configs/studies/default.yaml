# Default study: what `vcmap run` computes when no study file is given.
#
# The paper robot (configs/paper_robot.yaml, Table II of the RA-L 2021 paper) with a 20 mm
# stem: its workspace and the CC-vs-VC discrepancy map. Both segments bend in the same
# direction (delta2 zipped with delta1), segment 1 from 0 to 120 deg, segment 2 at 0, 45
# and 90 deg, under a tip weight of 0, 20 and 40 g along +y_w (gravity).
#
#   vcmap run                         # writes vcmap_default.h5 (+ vcmap_default.xmf)
#   vcmap info vcmap_default.h5
#
# Plot: tip_discrepancy over (delta1, theta1) at each tip_force and theta2; the workspace
# cloud of tip_position coloured by tip_discrepancy; shapes in ParaView via the .xmf.
name: paper robot workspace and CC-vs-VC discrepancy (default study)
description: >-
  Paper robot, 20 mm feed. Axes: tip weight (0, 20, 40 g along +y_w), bend direction of
  both segments (delta1 = delta2), bend of segment 2, bend of segment 1 (the row).

conditions:
  feed: 20mm

axes:
  - {param: tip_force, values: [0g, 20g, 40g], direction: [0, 1, 0]}
  - zip:
      - {param: delta1, linspace: [0deg, 345deg, 24]}
      - {param: delta2, linspace: [0deg, 345deg, 24]}
  - {param: theta2, values: [0deg, 45deg, 90deg]}
  - {param: theta1, linspace: [0deg, 120deg, 41]}

outputs:
  solver: true
  tip: true
  tip_rotation: true
  shape: 21
  cc: true
  discrepancy: true
  assumption3: true
