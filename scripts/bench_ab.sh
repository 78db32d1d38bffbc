#!/usr/bin/env bash
# Old against new benchmark binaries, alternately in one run (README, "Performance"):
#   bash scripts/bench_ab.sh OLD/vcmap-bench NEW/vcmap-bench 'FILTER'
# Runs ROUNDS rounds (default 3) of old then new on the Google Benchmark FILTER (minimum
# time MINTIME s per benchmark, default 0.5), keeps the JSON of each in OUTDIR (default a
# new temporary directory) and prints per benchmark the median real time of each binary,
# new/old, the speed-up and each side's spread ((max - min) / median over the rounds).
# NICE=N runs the binaries under nice -n N (default 0).
set -euo pipefail
[ $# -eq 3 ] || { echo "usage: bash scripts/bench_ab.sh OLD_BENCH NEW_BENCH FILTER" >&2; exit 2; }
old=$1 new=$2 filter=$3 rounds=${ROUNDS:-3}
for b in "$old" "$new"; do [ -x "$b" ] || { echo "bench_ab: '$b' is not an executable" >&2; exit 2; }; done
case "$rounds" in ''|*[!0-9]*|0) echo "bench_ab: ROUNDS='$rounds': expected a positive integer" >&2; exit 2;; esac
out=${OUTDIR:-$(mktemp -d)}
mkdir -p "$out"
for r in $(seq "$rounds"); do
  for w in old new; do
    b=$old; [ "$w" = new ] && b=$new
    nice -n "${NICE:-0}" "$b" --benchmark_filter="$filter" --benchmark_min_time="${MINTIME:-0.5}" \
      --benchmark_format=json > "$out/$w.$r.json" 2>/dev/null
  done
done
/usr/bin/python3 - "$out" "$rounds" <<'PY'
import collections, json, statistics, sys
out, rounds = sys.argv[1], int(sys.argv[2])
d = {'old': collections.defaultdict(list), 'new': collections.defaultdict(list)}
units = {}
for w in d:
    for r in range(1, rounds + 1):
        for b in json.load(open(f"{out}/{w}.{r}.json"))['benchmarks']:
            if 'real_time' not in b or b.get('error_occurred'):
                continue
            d[w][b['name']].append(b['real_time'])
            units[b['name']] = b.get('time_unit', '')
if not d['old']:
    sys.exit("bench_ab: no benchmark matched the filter")
spread = lambda v: 100 * (max(v) - min(v)) / statistics.median(v)
for name, o in d['old'].items():
    n = d['new'].get(name)
    if not n:
        continue
    mo, mn = statistics.median(o), statistics.median(n)
    print(f"{name:52s} {mo:9.4g} {mn:9.4g} {units[name]:2s} new/old {mn / mo:5.3f} "
          f"speedup {mo / mn:5.2f}x spread {spread(o):.1f}%/{spread(n):.1f}%")
PY
