# Test study for the interruption tests (tests/run_cli_test.cpp): long enough (about
# 2-4 s on one thread) to be interrupted mid-run, 400 rows of 50 points.
name: cli interruption test
conditions: {feed: 20mm, tip_force: [0, 10g, 0]}
axes:
  - zip:
      - {param: delta1, linspace: [0deg, 351deg, 40]}
      - {param: delta2, linspace: [0deg, 351deg, 40]}
  - {param: theta2, linspace: [0deg, 90deg, 10]}
  - {param: theta1, linspace: [0deg, 120deg, 50]}
outputs: {tip: true, shape: 11, cc: true, discrepancy: true}
