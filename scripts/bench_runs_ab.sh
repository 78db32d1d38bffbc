#!/usr/bin/env bash
# Whole `vcmap run`s, old binary against new, alternately (README, "Performance"):
#   bash scripts/bench_runs_ab.sh OLD/vcmap NEW/vcmap [STUDY ...]
# For each study (default: default workspace discrepancy small_ik, from configs/studies)
# runs ROUNDS rounds (default 3) of old then new on one thread (--threads 1, each binary at
# its default compression; process start and file layout included) and prints the best
# wall time of each and the speed-up.
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: bash scripts/bench_runs_ab.sh OLD_VCMAP NEW_VCMAP [STUDY ...]" >&2; exit 2; }
root=$(cd "$(dirname "$0")/.." && pwd)
exec /usr/bin/python3 - "$root" "${ROUNDS:-3}" "$@" <<'PY'
import os, subprocess, sys, tempfile, time

def die(msg):
    print(msg, file=sys.stderr)
    sys.exit(2)

root, rounds, old, new, *studies = sys.argv[1:]
for b in (old, new):
    if not os.access(b, os.X_OK):
        die(f"bench_runs_ab: '{b}' is not an executable")
if not rounds.isdigit() or int(rounds) < 1:
    die(f"bench_runs_ab: ROUNDS='{rounds}': expected a positive integer")
studies = studies or ["default", "workspace", "discrepancy", "small_ik"]
with tempfile.TemporaryDirectory() as work:
    out = os.path.join(work, "t.h5")
    for s in studies:
        cfg = os.path.join(root, "configs", "studies", s + ".yaml")
        if not os.path.isfile(cfg):
            die(f"bench_runs_ab: no study '{cfg}'")
        best = {old: float("inf"), new: float("inf")}
        for _ in range(int(rounds)):
            for b in (old, new):
                t0 = time.perf_counter()
                subprocess.run([b, "run", cfg, "-o", out, "--force", "-q", "--threads", "1"],
                               check=True, stdout=subprocess.DEVNULL)
                best[b] = min(best[b], time.perf_counter() - t0)
        print(f"{s:14s} old {best[old]:.3f} s  new {best[new]:.3f} s  speedup {best[old] / best[new]:.2f}x")
PY
