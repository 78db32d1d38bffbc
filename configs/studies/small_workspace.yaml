# Small variant of workspace.yaml for tests and quick checks (48 points, well under 1 s).
#
#   vcmap run configs/studies/small_workspace.yaml -o small_workspace.h5
name: paper robot workspace (small)
axes:
  - {param: feed, values: [0mm, 40mm]}
  - zip:
      - {param: delta1, values: [0deg, 90deg, 180deg, 270deg]}
      - {param: delta2, values: [0deg, 90deg, 180deg, 270deg]}
  - {param: theta1, linspace: [0deg, 100deg, 6]}
conditions:
  theta: [0deg, 45deg]
outputs:
  solver: true
  tip: true
  tip_rotation: true
  rings: true
  shape: 11
