# Test study of `vcmap summarize`: one unloaded 4-rod segment on a flexible stem, whose
# tip set over feed x theta1 x delta1 is a solid of revolution with a closed-form volume
# (docs/model.md §14.3; tests/summary_test.cpp). Two designs (L_all); 9 x 17 x 37 points each.
#
#   vcmap run tests/data/studies/summary_revolution.yaml -o rev.h5
#   vcmap summarize rev.h5 -o rev_summary.h5 --csv rev_summary.csv
name: summary check - one segment, solid of revolution
robot:
  name: single segment with stem
  rod: {diameter: 0.4mm, E: 50GPa, nu: 0.33}
  segments:
    - length: 50mm
      rod_total_length: 500mm
      rods: {count: 4, pitch_radius: 1mm}
  stem: {bending_stiffness_rel_rod: 40}
  end_effector_length: 5mm
axes:
  - {param: rod_total_length, values: [400mm, 600mm]}
  - {param: feed, linspace: [10mm, 30mm, 9]}
  - {param: theta1, linspace: [0deg, 120deg, 17]}
  - {param: delta1, linspace: [0deg, 360deg, 37]}
outputs: {solver: false, tip: true}
