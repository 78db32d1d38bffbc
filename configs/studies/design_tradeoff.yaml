# Design trade-off: rod diameter x pitch radius x rod total length (L_all), within the
# operating limits of nitinol rods and their actuators, summarised per design.
#
# Each design point is a different robot (built once per combination): the paper robot
# (Table II) with `limits:` added. Per design, the actuation is swept over segment 1's
# bend (0-120 deg) and direction (full circle) and the stem feed (0, 40, 80 mm), segment 2
# fixed at 45 deg in segment 1's plane (delta2 = delta1, a zipped axis), 20 g tip weight
# along +y_w. `rod_total_length` sets L_all of segment 1; segment 2 keeps its 25 mm offset.
# Thick rods on a small pitch circle overlap: those designs are recorded with status
# invalid_input (NaN outputs). 72 designs x 936 actuations = 67,392 points.
#
# The limits: 1 % surface strain (a conservative fatigue limit for superelastic nitinol,
# whose recoverable strain is 6-8 %), 10 N per rod (a small linear actuator), the feed
# range of the paper's robot. `feasible` marks the points inside them, `binding_limit`
# names the limit with the smallest margin.
#
#   vcmap run configs/studies/design_tradeoff.yaml -o design.h5
#   vcmap summarize design.h5 -o design_summary.h5 --pareto feasible_fraction,min_stiffness_x
#   vcmap-plot pareto design_summary.h5 --x feasible_fraction --y min_stiffness_x --color max_rod_strain -o pareto.png
#   vcmap-plot map design.h5 limit_margin --x theta1 --y delta1 --sel rod_diameter=0.5mm --sel pitch_radius=0.6mm ...
#
# README "Design trade-off" says which designs win, on what, and why.
name: design trade-off - rod diameter x pitch radius x L_all, within limits
description: >-
  Paper-robot variants over rod diameter (0.25-0.5 mm), pitch radius (0.6-1.2 mm) and
  rod total length (400-800 mm), each swept over its actuation and feed with a 20 g tip
  weight: tip, CC-vs-VC discrepancy, stiffness, rod loads, dexterity and the limit
  verdict per point; `vcmap summarize` reduces them to figures of merit per design.

robot:
  name: paper robot with nitinol rod and actuator limits
  rod: {diameter: 0.37mm, E: 50GPa, nu: 0.33}
  segments:
    - {length: 43mm, rod_total_length: 543mm, rods: {pitch_radius: 0.85mm, angles: [0deg, 90deg, 180deg, 270deg]}}
    - {length: 25mm, rod_total_length: 568mm, rods: {pitch_radius: 0.85mm, angles: [45deg, 135deg, 225deg, 315deg]}}
  stem: {bending_stiffness_rel_rod: 42.7, feed: 0mm}
  end_effector_length: 10mm
  limits: {rod_strain: 1%, rod_force: 10N, feed: [0mm, 80mm]}

conditions:
  theta: [0deg, 45deg]
  delta: [0deg, 0deg]
  tip_force: [0, 20g, 0]

axes:
  - {param: rod_diameter, linspace: [0.25mm, 0.5mm, 6]}
  - {param: pitch_radius, linspace: [0.6mm, 1.2mm, 4]}
  - {param: rod_total_length, values: [400mm, 600mm, 800mm]}
  - {param: feed, values: [0mm, 40mm, 80mm]}
  - zip:
      - {param: delta1, linspace: [0deg, 345deg, 24]}
      - {param: delta2, linspace: [0deg, 345deg, 24]}
  - {param: theta1, linspace: [0deg, 120deg, 13]}

outputs:
  solver: true
  tip: true
  cc: true
  discrepancy: true
  stiffness: true
  rod_loads: true
  dexterity: true
