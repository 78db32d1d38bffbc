# Small variant of design_tradeoff.yaml for tests and quick checks (3 x 3 x 2 designs,
# 5 points each; the 0.5 mm rods on a 0.6 mm pitch circle overlap: invalid_input).
#
#   vcmap validate configs/studies/small_design.yaml
name: design trade-off (small)
conditions:
  theta: [0deg, 45deg]
  feed: 20mm
  tip_force: [0, 20g, 0]
axes:
  - {param: rod_diameter, values: [0.3mm, 0.37mm, 0.5mm]}
  - {param: pitch_radius, values: [0.6mm, 0.85mm, 1.2mm]}
  - {param: rod_total_length, values: [543mm, 700mm]}
  - {param: theta1, linspace: [0deg, 90deg, 5]}
outputs:
  solver: true
  tip: true
  cc: true
  discrepancy: true
