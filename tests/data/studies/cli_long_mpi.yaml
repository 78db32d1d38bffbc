# Test study for the MPI interruption tests (tests/mpi_run_cli_test.cpp) and the Python
# package's KeyboardInterrupt test (python/tests/test_study.py): 1600 rows of 50 points,
# about 1.2 s on one thread, so that a run on 2-3 ranks lasts long enough to be
# interrupted mid-run; not in the sanitizer stage.
name: cli interruption test (MPI)
conditions: {feed: 20mm, tip_force: [0, 10g, 0]}
axes:
  - zip:
      - {param: delta1, linspace: [0deg, 351deg, 40]}
      - {param: delta2, linspace: [0deg, 351deg, 40]}
  - {param: theta2, linspace: [0deg, 90deg, 40]}
  - {param: theta1, linspace: [0deg, 120deg, 50]}
outputs: {tip: true, shape: 11, cc: true, discrepancy: true}
