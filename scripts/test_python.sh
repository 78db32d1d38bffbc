#!/usr/bin/env bash
# Builds the Python module (and the CLI its tests compare messages with) into ./build and
# runs the pytest suite of python/tests on /usr/bin/python3 (Debian's python3-pytest),
# time-boxed (10 minutes). Installs what is missing first (scripts/setup.sh). Extra
# arguments go to pytest (e.g. -k batch). Same as `ctest --test-dir build -L python`.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc 2>/dev/null || echo 2)
bash scripts/setup.sh
source scripts/ccache.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DVCMAP_PYTHON=ON "${vcmap_launcher[@]}" >/dev/null
cmake --build build -j"$jobs" --target vcmap_python vcmap
export PYTHONPATH="$PWD/build/python${PYTHONPATH:+:$PYTHONPATH}"
export VCMAP_EXE="$PWD/build/analyzer/vcmap" VCMAP_SOURCE_DIR="$PWD"
timeout 600 /usr/bin/python3 -m pytest -q -p no:cacheprovider python/tests "$@"
