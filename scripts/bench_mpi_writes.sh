#!/usr/bin/env bash
# The MPI write path against the single-process program, and against an older MPI build.
#
#   bash scripts/bench_mpi_writes.sh [BEFORE_EXE] [REPEATS]
#
# Needs the MPI build (./build-mpi). BEFORE_EXE (optional): the vcmap of an MPI build of
# an earlier revision (e.g. one with the collective parallel-HDF5 writes), measured alike.
# Prints, best of REPEATS (default 3) runs each:
#  1. wall times on configs/studies/discrepancy.yaml and default.yaml: one process with 2
#     threads, and `mpirun -n 2 --oversubscribe` with 1 thread per rank; every output
#     compared with the single-process one, every dataset bit for bit (h5py);
#  2. the write cost per row of each rank for 1, 2, 4 and 8 ranks (oversubscribed) on a
#     study whose rows are cheap to compute (1000 rows of 4 points, tip and 21-sample
#     shapes), from the per-rank figures the run prints.
# Times are the runs' own "wall time" (from the layout to the last row, without MPI's
# start-up) and, in brackets, the whole command's.
set -euo pipefail
cd "$(dirname "$0")/.."
before=${1:-}
reps=${2:-3}
exe=$PWD/build-mpi/analyzer/vcmap
[ -x "$exe" ] || { echo "bench_mpi_writes: no $exe (README, Running on a cluster)" >&2; exit 2; }
work=$(mktemp -d /tmp/vcmap_bench_mpiw.XXXXXX)
trap 'rm -rf "$work"' EXIT
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
cat > "$work/cheap.yaml" <<'EOF'
name: MPI write-cost benchmark (rows cheap to compute)
conditions: {feed: 20mm}
axes:
  - {param: delta1, linspace: [0deg, 358.2deg, 200]}
  - {param: theta2, linspace: [0deg, 90deg, 5]}
  - {param: theta1, linspace: [0deg, 30deg, 4]}
outputs: {tip: true, shape: 21}
EOF

equal() {  # A.h5 B.h5: every dataset bit for bit
  /usr/bin/python3 - "$1" "$2" <<'PY'
import sys, h5py
a, b = h5py.File(sys.argv[1], "r"), h5py.File(sys.argv[2], "r")
ok = list(a) == list(b) and all(
    (list(a[n][()]) == list(b[n][()])) if a[n].dtype.kind == "O" else a[n][()].tobytes() == b[n][()].tobytes()
    for n in a if isinstance(a[n], h5py.Dataset))
print("equal" if ok else "DIFFERENT")
PY
}

# one EXE RANKS THREADS STUDY OUT: runs once, leaves OUT and OUT.log; prints "run_s cmd_s"
one() {
  local x=$1 n=$2 t=$3 study=$4 out=$5 t0 t1
  rm -f "$out" "$out.partial" "${out%.h5}.xmf"
  t0=$(date +%s.%N)
  if [ "$n" = 0 ]; then
    "$x" run "$study" -o "$out" --threads "$t" --progress-interval 1000 > /dev/null 2> "$out.log"
  else
    mpirun -n "$n" --oversubscribe --bind-to none "$x" run "$study" -o "$out" --threads "$t" \
      --progress-interval 1000 > /dev/null 2> "$out.log"
  fi
  t1=$(date +%s.%N)
  echo "$(grep -o 'wall time [0-9.]* s' "$out.log" | awk '{print $3}') $(echo "$t1 - $t0" | bc)"
}

# best EXE RANKS THREADS STUDY OUT: best of $reps; prints "run_s cmd_s" of the fastest run
best() {
  local b="" r
  for _ in $(seq "$reps"); do
    r=$(one "$@")
    if [ -z "$b" ] || [ "$(echo "${r% *} < ${b% *}" | bc)" = 1 ]; then b=$r; cp "$5.log" "$5.best.log"; fi
  done
  echo "$b"
}

echo "== wall time, best of $reps (s: the run's own [the whole command])"
for s in discrepancy default; do
  study=configs/studies/$s.yaml
  ser=$(best "$exe" 0 2 "$study" "$work/$s.ser.h5")
  echo "$s: single process 2 threads: ${ser% *} [${ser#* }]"
  for v in after before; do
    x=$exe; [ $v = before ] && x=$before
    [ -n "$x" ] || continue
    m=$(best "$x" 2 1 "$study" "$work/$s.$v.h5")
    ratio=$(echo "scale=2; ${m% *} / ${ser% *}" | bc)
    echo "$s: mpirun -n 2 x 1 thread ($v): ${m% *} [${m#* }]  = ${ratio}x single; $(equal "$work/$s.ser.h5" "$work/$s.$v.h5")"
  done
done

echo; echo "== write cost per row and rank, $work/cheap.yaml (1000 rows x 4 points), best of $reps"
for v in before after; do
  x=$exe; [ $v = before ] && x=$before
  [ -n "$x" ] || continue
  for n in 1 2 4 8; do
    r=$(best "$x" "$n" 1 "$work/cheap.yaml" "$work/cheap.$v.$n.h5")
    /usr/bin/python3 - "$work/cheap.$v.$n.h5.best.log" "$v" "$n" "${r% *}" <<'PY'
import re, sys
log, v, n, wall = open(sys.argv[1]).read(), sys.argv[2], sys.argv[3], sys.argv[4]
old = re.findall(r"rank (\d+): (\d+) rows, engine [0-9.]+ s, collective writes ([0-9.]+) s, flushes ([0-9.]+) s", log)
new = re.findall(r"rank (\d+): \d+ rows computed, engine [0-9.]+ s; (writes|sends) ([0-9.]+) s for (\d+) rows", log)
if old:
    per = [1e3 * (float(w) + float(f)) / int(rows) for _, rows, w, f in old if int(rows)]
    print(f"{v:6} {n} rank(s): wall {wall} s; collective writes + flushes per row of each rank: "
          + ", ".join(f"{p:.2f}" for p in per) + " ms")
else:
    parts = [f"rank {r} {kind} {1e3 * float(s) / max(1, int(rows)):.3f}" for r, kind, s, rows in new]
    print(f"{v:6} {n} rank(s): wall {wall} s; per row [ms]: " + ", ".join(parts))
PY
  done
done
