#!/usr/bin/env bash
# Configures and builds vcmap (Release, -O3) into ./build. Extra args go to cmake.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/ccache.sh
jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release "${vcmap_launcher[@]}" "$@" >/dev/null
cmake --build build -j"$jobs"
