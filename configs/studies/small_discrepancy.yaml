# Small variant of discrepancy.yaml for tests and quick checks (60 points).
#
#   vcmap run configs/studies/small_discrepancy.yaml -o small_discrepancy.h5
#   vcmap-plot map small_discrepancy.h5 tip_discrepancy --x delta1 --y theta1
name: paper robot CC-vs-VC discrepancy (small)
conditions:
  feed: 40mm
  theta: [0deg, 30deg]
axes:
  - {param: tip_force, values: [0g, 20g, 40g], direction: [0, 1, 0]}
  - zip:
      - {param: delta1, values: [0deg, 90deg, 180deg, 270deg]}
      - {param: delta2, values: [0deg, 90deg, 180deg, 270deg]}
  - {param: theta1, linspace: [0deg, 120deg, 5]}
outputs:
  solver: true
  tip: true
  shape: 11
  cc: true
  discrepancy: true
  assumption3: true
