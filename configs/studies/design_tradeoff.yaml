# Design trade-off: rod diameter x pitch radius x rod total length (L_all).
#
# Each design point is a different robot (built once per combination). The paper robot
# otherwise: segment 1 bends from 0 to 90 deg along the row, segment 2 fixed at 45 deg in
# the same direction, 20 mm feed, 20 g tip weight along +y_w. `rod_total_length` sets
# L_all of segment 1; segment 2 keeps its 25 mm offset (L_all,2 = L_all,1 + 25 mm).
# Thick rods on a small pitch circle overlap: those designs are recorded with status
# invalid_input (NaN outputs), which maps the feasible region. 3,990 points.
#
#   vcmap validate configs/studies/design_tradeoff.yaml     # counts the invalid designs
#   vcmap run configs/studies/design_tradeoff.yaml -o design.h5
#   vcmap-plot map design.h5 tip_discrepancy --x pitch_radius --y rod_diameter --sel theta1=1.57 --sel rod_total_length=0.6
name: design trade-off - rod diameter x pitch radius x L_all
description: >-
  Tip position and CC-vs-VC discrepancy of paper-robot variants over rod diameter
  (0.25-0.5 mm), pitch radius (0.6-1.2 mm) and rod total length (400-800 mm).

conditions:
  theta: [0deg, 45deg]
  delta: [0deg, 0deg]
  feed: 20mm
  tip_force: [0, 20g, 0]

axes:
  - {param: rod_diameter, linspace: [0.25mm, 0.5mm, 6]}
  - {param: pitch_radius, linspace: [0.6mm, 1.2mm, 7]}
  - {param: rod_total_length, linspace: [400mm, 800mm, 5]}
  - {param: theta1, linspace: [0deg, 90deg, 19]}

outputs:
  solver: true
  tip: true
  cc: true
  discrepancy: true
