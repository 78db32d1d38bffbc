#!/usr/bin/env bash
# The sanitizer stage: builds the tests with AddressSanitizer + UndefinedBehaviorSanitizer
# (clang, -O1, line tables) into ./build-asan, together with the libFuzzer targets
# (-DVCMAP_FUZZ=ON: one clang tree serves both; scripts/fuzz.sh runs them), and runs
# every suite except the long ones listed in `long` below (they run in the Release suite).
#
#   bash scripts/sanitize.sh               # build, then the quick suites (the CI stage)
#   bash scripts/sanitize.sh --build-only  # build only (e.g. before scripts/fuzz.sh)
#   bash scripts/sanitize.sh --run-only    # the quick suites of the last build
#   bash scripts/sanitize.sh --all         # every suite, the long ones too (by hand)
#
# A sanitizer report aborts the test (abort_on_error, halt_on_error, and UBSan built
# with -fno-sanitize-recover), which ctest counts as failed: exit status 1. A hang fails
# too: each test has a timeout of VCMAP_ASAN_TEST_TIMEOUT s (default 300; the slowest
# suite run here takes about 40 s of CPU under the sanitizers), ctest marks a test that
# runs over it as failed. The stage as a whole has a cap as well (VCMAP_ASAN_STAGE_CAP s,
# default 1500); hitting it means a machine far slower than the CI budget assumes, and
# fails with a message saying so.
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:-quick}
jobs=$(nproc 2>/dev/null || echo 2)
CXX=${VCMAP_ASAN_CXX:-clang++-14}
CC=${VCMAP_ASAN_CC:-clang-14}
# Test executables left to the Release run (not even built here): the discrete-disk
# solves and disk maps (minutes each at -O1 under the sanitizers; the parsers and writers
# they use are covered by the suites that do run here) and the plot script (Python).
# Every other tests/*_test.cpp is built and run, so a new suite is covered by default.
long=(disk_model_test disk_study_test cli_disks_map_test plot_test)
# Single tests left to the Release run: each runs a whole study two or three times
# (tests/data/studies/cli_long.yaml, 40,000 points, or the default study; minutes under
# the sanitizers) or only renders plots in Python. The paths they cover (kill -9 and
# SIGINT then resume, the default run) are exercised here by the shorter H5Resume,
# StudyRunner and RunCli tests.
long_tests=(RunCli.KillMinus9ThenResumeGivesIdenticalDatasets RunCli.SigintStopsCleanlyAndAChangedStudyIsNotResumed
            RunCli.DefaultStudyRunsWithoutArguments RunCli.PlotsRenderForTheShippedSmallStudies)
exes=(fuzz_replay_test)
for f in tests/*_test.cpp; do
  n=$(basename "$f" .cpp)
  [[ "$n" == mpi_* || " ${long[*]} " == *" $n "* ]] || exes+=("$n")
done

case "$mode" in quick|--build-only|--run-only|--all) ;; *)
  echo "sanitize: unknown mode '$mode' (expected --build-only, --run-only or --all)" >&2; exit 2 ;;
esac
build() {
  local t0
  t0=$(date +%s)
  source scripts/ccache.sh
  cmake -S . -B build-asan "${vcmap_launcher[@]}" -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -gline-tables-only" \
    -DCMAKE_C_FLAGS_DEBUG="-O1 -gline-tables-only" -DCMAKE_CXX_COMPILER="$CXX" -DCMAKE_C_COMPILER="$CC" \
    -DVCMAP_FUZZ=ON -DVCMAP_BUILD_BENCH=OFF -DVCMAP_PYTHON=OFF \
    -DVCMAP_TEST_TIMEOUT="${VCMAP_ASAN_TEST_TIMEOUT:-300}" >/dev/null
  if [ "$mode" = "--all" ]; then
    cmake --build build-asan -j"$jobs"
  else
    cmake --build build-asan -j"$jobs" --target vcmap fuzz_targets "${exes[@]}"
  fi
  echo "sanitize: build $(( $(date +%s) - t0 )) s"
}
[ "$mode" = "--run-only" ] || build
[ "$mode" = "--build-only" ] && exit 0

export ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1:strict_string_checks=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
exclude=()
if [ "$mode" != "--all" ]; then  # gtest_discover_tests stands in X_NOT_BUILT for unbuilt ones
  exclude=(-E "^(($(IFS='|'; echo "${long[*]}"))_NOT_BUILT|$(IFS='|'; echo "${long_tests[*]//./\\.}"))\$")
fi
run_start=$(date +%s)
cap=${VCMAP_ASAN_STAGE_CAP:-1500}
rc=0
timeout -k 30 "$cap" ctest --test-dir build-asan --output-on-failure -j"$jobs" -LE mpi "${exclude[@]}" || rc=$?
echo "sanitize: tests $(( $(date +%s) - run_start )) s (rc $rc)"
if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then
  echo "sanitize: the test run hit the stage cap of $cap s: a machine far slower than budgeted (no single test hung: each has its own timeout)" >&2
fi
exit "$rc"
