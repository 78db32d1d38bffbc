# Test study for the interruption tests (tests/run_cli_test.cpp, tests/faults_cli_test.cpp):
# long enough to be interrupted mid-run, 800 rows of 50 points (about 0.6 s on one thread
# of the 2026-12 test machines; 400 rows took 0.33 s, too close to the kill -9 test's
# 0.15 s after the first progress line).
name: cli interruption test
conditions: {feed: 20mm, tip_force: [0, 10g, 0]}
axes:
  - zip:
      - {param: delta1, linspace: [0deg, 355.5deg, 80]}
      - {param: delta2, linspace: [0deg, 355.5deg, 80]}
  - {param: theta2, linspace: [0deg, 90deg, 10]}
  - {param: theta1, linspace: [0deg, 120deg, 50]}
outputs: {tip: true, shape: 11, cc: true, discrepancy: true}
