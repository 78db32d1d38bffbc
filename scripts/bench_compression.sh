#!/usr/bin/env bash
# Compression by measurement: runs shipped studies on one thread at each deflate level
# and prints, per study and level, the file size, points/s, and the share of the run's
# CPU time spent compressing (the `writer:` line of `vcmap run`, measured as thread CPU
# time on the workers, so other load on the machine does not inflate it).
#
#   bash scripts/bench_compression.sh [BUILD_DIR] [LEVELS] [STUDIES...]
#   bash scripts/bench_compression.sh build "0 1 4" configs/studies/default.yaml
#
# Levels are passed to `vcmap run --deflate` (0 = shuffle only). Rounds (env ROUNDS,
# default 2) alternate the levels, and the table keeps each level's fastest round.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"
levels="${2:-0 1 2 4 6 9}"
shift $(( $# > 2 ? 2 : $# ))
studies=("$@")
[ ${#studies[@]} -gt 0 ] || studies=("$here"/configs/studies/{default,discrepancy,workspace,design_tradeoff,ik_reachability,ik_orientation}.yaml)
exe="$build/analyzer/vcmap"
[ -x "$exe" ] || { echo "bench_compression: no $exe (build first)" >&2; exit 2; }
rounds="${ROUNDS:-2}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
printf '%-22s %5s %12s %7s %11s %9s\n' study level bytes ratio points/s compress%
for s in "${studies[@]}"; do
  name="$(basename "$s" .yaml)"
  declare -A best_pps=() bytes=() frac=()
  for ((r = 0; r < rounds; ++r)); do
    for L in $levels; do
      log="$("$exe" run "$s" -o "$tmp/o.h5" --threads 1 --deflate "$L" --force --progress-interval 1000 2>&1 >/dev/null)"
      pps="$(sed -n 's/.* \([0-9]*\) points\/s.*/\1/p' <<<"$log" | head -1)"
      pct="$(sed -n 's/.*CPU on the workers, \([0-9.]*\) %.*/\1/p' <<<"$log" | head -1)"
      if [ -z "${best_pps[$L]:-}" ] || [ "$pps" -gt "${best_pps[$L]}" ]; then best_pps[$L]=$pps; frac[$L]=$pct; fi
      bytes[$L]="$(stat -c %s "$tmp/o.h5")"
    done
  done
  first="${levels%% *}"
  for L in $levels; do
    ratio="$(awk -v a="${bytes[$L]}" -v b="${bytes[$first]}" 'BEGIN { printf "%.3f", a / b }')"
    printf '%-22s %5s %12s %7s %11s %9s\n' "$name" "$L" "${bytes[$L]}" "$ratio" "${best_pps[$L]}" "${frac[$L]}"
  done
  unset best_pps bytes frac
done
