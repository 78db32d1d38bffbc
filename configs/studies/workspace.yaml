# Workspace map of the paper robot (configs/paper_robot.yaml, RA-L 2021 Table II).
#
# theta/delta grids at stem feeds of 0, 40 and 80 mm, unloaded. Both segments bend in
# the same direction (delta2 zipped with delta1); segment 2 from 0 to 90 deg, segment 1
# from 0 to 120 deg along the row (warm-started chain). 18,900 points.
#
#   vcmap validate configs/studies/workspace.yaml
#   vcmap run configs/studies/workspace.yaml -o workspace.h5
#   vcmap-plot workspace workspace.h5 --color feed        # tip cloud per feed
#   vcmap-plot shapes workspace.h5 --sel feed=0.04 --sel delta1=0
#   (ParaView: open workspace.xmf, colour by status or axis values)
name: paper robot workspace at feed 0, 40, 80 mm
description: >-
  Tip positions, orientations, ring positions and backbone shapes of the paper robot over
  the bend of both segments (same direction) at three stem feeds, no load.

axes:
  - {param: feed, values: [0mm, 40mm, 80mm]}
  - zip:
      - {param: delta1, linspace: [0deg, 350deg, 36]}
      - {param: delta2, linspace: [0deg, 350deg, 36]}
  - {param: theta2, linspace: [0deg, 90deg, 7]}
  - {param: theta1, linspace: [0deg, 120deg, 25]}

outputs:
  solver: true
  tip: true
  tip_rotation: true
  rings: true
  shape: 21
