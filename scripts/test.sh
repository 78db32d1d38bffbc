#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole test suite (ctest: the GoogleTest
# suites and, label python, the pytest suite of the Python package on /usr/bin/python3),
# then the MPI build's tests (ctest -L mpi in ./build-mpi).
# With VCMAP_SANITIZE=1 it also builds the tests with AddressSanitizer + UBSan (Debug)
# into ./build-asan and runs them there.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
jobs=$(nproc 2>/dev/null || echo 2)
ctest --test-dir build --output-on-failure -j"$jobs"
# The MPI build (-DVCMAP_MPI=ON: Open MPI + Debian's parallel HDF5, explicitly h5pcc so
# that CMake does not pick the serial library) and its tests (label mpi; they start
# mpirun themselves and set Open MPI's run-as-root variables for it only).
cmake -S . -B build-mpi -DCMAKE_BUILD_TYPE=Release -DVCMAP_MPI=ON -DVCMAP_BUILD_BENCH=OFF \
  -DHDF5_C_COMPILER_EXECUTABLE=/usr/bin/h5pcc >/dev/null
cmake --build build-mpi -j"$jobs" --target vcmap mpi_run_cli_test
ctest --test-dir build-mpi -L mpi --output-on-failure
if [ "${VCMAP_SANITIZE:-0}" = "1" ]; then
  cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Debug -DVCMAP_SANITIZE=ON -DVCMAP_BUILD_BENCH=OFF >/dev/null
  cmake --build build-asan -j"$jobs"
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan --output-on-failure -j"$jobs"
fi
