#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole test suite (ctest: the GoogleTest
# suites and, label python, the pytest suite of the Python package on /usr/bin/python3),
# then the MPI build's tests (ctest -L mpi in ./build-mpi).
# Then (unless VCMAP_SANITIZE=0) it runs the sanitizer stage
# (scripts/sanitize.sh: the quick suites under ASan + UBSan, clang, ./build-asan) and the
# fuzz stage (scripts/fuzz.sh: each libFuzzer target for VCMAP_FUZZ_SECONDS, default 20).
# Every stage prints its wall time ("time: STAGE N s").
set -euo pipefail
cd "$(dirname "$0")/.."
stage() {  # stage NAME COMMAND...: runs it, prints its wall time, passes its failure on
  local name=$1 t0 rc=0
  shift
  t0=$(date +%s)
  "$@" || rc=$?
  echo "time: $name $(( $(date +%s) - t0 )) s$([ "$rc" -eq 0 ] || echo " (FAILED, rc $rc)")"
  return "$rc"
}
jobs=$(nproc 2>/dev/null || echo 2)
stage setup bash scripts/setup.sh
stage release-build bash scripts/build.sh
stage release-tests ctest --test-dir build --output-on-failure -j"$jobs"
# The MPI build (-DVCMAP_MPI=ON: Open MPI + Debian's parallel HDF5, explicitly h5pcc so
# that CMake does not pick the serial library) and its tests (label mpi; they start
# mpirun themselves and set Open MPI's run-as-root variables for it only).
mpi_build() {
  source scripts/ccache.sh  # core/ and the paper robot come from the Release build's cache
  cmake -S . -B build-mpi -DCMAKE_BUILD_TYPE=Release -DVCMAP_MPI=ON -DVCMAP_BUILD_BENCH=OFF "${vcmap_launcher[@]}" \
    -DHDF5_C_COMPILER_EXECUTABLE=/usr/bin/h5pcc >/dev/null
  cmake --build build-mpi -j"$jobs" --target vcmap mpi_run_cli_test
}
stage mpi-build mpi_build
stage mpi-tests ctest --test-dir build-mpi -L mpi --output-on-failure
if [ "${VCMAP_SANITIZE:-1}" = "1" ]; then
  stage sanitize-build bash scripts/sanitize.sh --build-only
  stage sanitize-tests bash scripts/sanitize.sh --run-only
  stage fuzz bash scripts/fuzz.sh all "${VCMAP_FUZZ_SECONDS:-20}"
fi
