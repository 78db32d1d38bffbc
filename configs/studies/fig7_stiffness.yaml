# Fig. 7 of the VCM paper (RA-L 2021, section IV): tip stiffness of one 4-rod continuum
# segment against segment length and bend angle.
#
# One segment of the paper's rods (Table II: d = 0.37 mm, E = 50 GPa, rho = 0.85 mm, four
# rods at 0/90/180/270 deg; nu = 0.33 assumed), no stem, no end effector, no load, bent
# towards +x_w (delta1 = 0). The rods run 500 mm from the actuator to the base ring, as on
# the paper robot (L_all,1 = 543 mm for L_1 = 43 mm), so L_all = L + 500 mm: the two are
# zipped. Per point: the tip compliance C (6x6, world, SI) by the implicit function
# theorem on the exact shooting Jacobian, k_x, k_y, k_z = 1 / C_aa (inf for the straight
# segment's inextensible axis) and the stability verdict (core/solvers/stiffness.hpp).
#
#   vcmap run configs/studies/fig7_stiffness.yaml
#
# The row is theta1, the commanded (CC-equivalent) bend angle; the segment's actual tip
# angle is theta1 cL / (1 + cL), c = EA rho^2 / (2 EI L_all) (docs/model.md §13), about 0.61 x
# at 20 mm and 0.82 x at 60 mm.
#
# Per point also the lumped-rod comparison (the paper's Fig. 7 a.2, `lumped: true`): a
# classical Cosserat rod of stiffness m K_B, m K_E bent by a tip couple to the VCM tip
# orientation, its k_x, k_y, k_z in lumped_directional_stiffness.
#
#   vcmap-plot stiffness fig7_stiffness.h5 --x theta1 --sel length1=0.04 --logy
#
# The row is the commanded angle; the paper's abscissa is the ACTUAL tip angle, which
# depends on L (tip_rotation is stored, so plots can use it). `vcmap stiffness --fig7
# [--csv fig7.csv]` runs the same sweep over the actual tip angle 0..90 deg instead.
name: Fig. 7 tip stiffness of one 4-rod segment (VCM)
description: >-
  One 4-rod segment with the paper's rods, L_all = L + 500 mm, no stem, no end effector,
  no load, bent towards +x_w. Axes: segment length (zipped with L_all), commanded bend
  angle (the row). Outputs: compliance, directional stiffness, stability, lumped-rod stiffness.

robot:
  name: Fig. 7 segment
  rod: {diameter: 0.37mm, E: 50GPa, nu: 0.33}
  segments:
    - length: 40mm
      rod_total_length: 540mm
      rods: {count: 4, pitch_radius: 0.85mm}
  end_effector_length: 0mm

conditions:
  theta: [0deg]
  delta: [0deg]
  feed: 0mm

axes:
  - zip:
      - {param: length1, values: [20mm, 30mm, 40mm, 50mm, 60mm]}
      - {param: rod_total_length1, values: [520mm, 530mm, 540mm, 550mm, 560mm]}
  - {param: theta1, linspace: [0deg, 120deg, 9]}

outputs:
  solver: true
  tip: true
  tip_rotation: true
  stiffness: true
  lumped: true
