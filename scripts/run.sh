#!/usr/bin/env bash
# Installs what is missing, builds, and runs the main job: the embedded default study
# (configs/studies/default.yaml) on the embedded paper robot (configs/paper_robot.yaml),
# i.e. its workspace and CC-vs-VC discrepancy map under 0/20/40 g tip weights, written to
# out/vcmap_default.h5 (+ .xmf for ParaView), then its standard plots as PNGs in out/.
# Re-running replaces out/vcmap_default.* (--force). Extra args go to `vcmap run`
# (e.g. --threads 1, --backend openmp, --quiet).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
mkdir -p out
./build/analyzer/vcmap run -o out/vcmap_default.h5 --force "$@"
./build/analyzer/vcmap info out/vcmap_default.h5 | head -n 12
plot=scripts/vcmap-plot
# 20 g weight (0.196 N), segment 2 bent 45 deg (0.785 rad): --sel takes SI values.
"$plot" map out/vcmap_default.h5 tip_discrepancy --x delta1 --y theta1 \
  --sel tip_force=0.196 --sel theta2=0.785 -o out/vcmap_default_discrepancy_map.png
"$plot" workspace out/vcmap_default.h5 --color tip_discrepancy -o out/vcmap_default_workspace.png
"$plot" shapes out/vcmap_default.h5 --sel tip_force=0.392 --sel theta2=0.785 --max 60 \
  --color tip_discrepancy -o out/vcmap_default_shapes.png
echo "main job: results in out/ (vcmap_default.h5, vcmap_default.xmf, vcmap_default_*.png)"
