#!/usr/bin/env bash
# Strong scaling of `vcmap run` under MPI on this machine and a weak-scaling estimate.
#
#   bash scripts/bench_mpi.sh [STUDY.yaml] [WRITE_RATE_GB_PER_S]
#
# Needs the MPI build (./build-mpi, see README "Running on a cluster (MPI)"). Runs the study
# (default configs/studies/discrepancy.yaml) single-process and under mpirun with 1 and 2
# ranks x 1 and 2 threads, static and dynamic distribution, checks that every output equals
# the single-process one (every dataset, bit for bit, h5py), and prints wall times, speed-ups, the per-row cost, the
# bytes written per row and the core count at which a shared file system writing
# WRITE_RATE GB/s (default 1) would bound the study.
set -euo pipefail
cd "$(dirname "$0")/.."
study=${1:-configs/studies/discrepancy.yaml}
rate_gbs=${2:-1}
exe=$PWD/build-mpi/analyzer/vcmap
[ -x "$exe" ] || { echo "bench_mpi: no $exe; build it: cmake -S . -B build-mpi -DVCMAP_MPI=ON -DHDF5_C_COMPILER_EXECUTABLE=/usr/bin/h5pcc && cmake --build build-mpi --target vcmap" >&2; exit 2; }
work=$(mktemp -d /tmp/vcmap_bench_mpi.XXXXXX)
trap 'rm -rf "$work"' EXIT
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
results=$work/results.txt
: > "$results"

one() {  # label ranks threads distribution
  local label=$1 ranks=$2 threads=$3 dist=$4 out=$work/$1.h5 log=$work/$1.log
  if [ "$ranks" = 0 ]; then
    "$exe" run "$study" -o "$out" --threads "$threads" --progress-interval 1000 2> "$log" > /dev/null
  else
    mpirun -n "$ranks" --bind-to none "$exe" run "$study" -o "$out" --threads "$threads" \
      --distribution "$dist" --progress-interval 1000 2> "$log" > /dev/null
  fi
  local wall
  wall=$(grep -o 'wall time [0-9.]* s' "$log" | awk '{print $3}')
  local same="-"
  if [ "$label" != serial_t1 ]; then
    if /usr/bin/python3 - "$work/serial_t1.h5" "$out" <<'PY'
import sys, h5py
a, b = h5py.File(sys.argv[1], "r"), h5py.File(sys.argv[2], "r")
ok = list(a) == list(b) and all(
    (list(a[n][()]) == list(b[n][()])) if a[n].dtype.kind == "O" else a[n][()].tobytes() == b[n][()].tobytes()
    for n in a if isinstance(a[n], h5py.Dataset))
sys.exit(0 if ok else 1)
PY
    then same=equal; else same=DIFFERENT; fi
  fi
  local bytes
  bytes=$(stat -c %s "$out")
  echo "$label $ranks $threads $dist $wall $bytes $same" >> "$results"
  grep '^rank ' "$log" | sed "s/^/  [$label] /" >> "$work/ranks.txt" || true
}

one serial_t1 0 1 -
one serial_t2 0 2 -
one mpi1_t1 1 1 dynamic
one mpi1_t2 1 2 dynamic
one mpi2_t1_static 2 1 static
one mpi2_t1_dynamic 2 1 dynamic
one mpi2_t2_static 2 2 static
one mpi2_t2_dynamic 2 2 dynamic

/usr/bin/python3 - "$results" "$study" "$rate_gbs" "$exe" <<'PY'
import sys, subprocess, re
res, study, rate, exe = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
rows = [l.split() for l in open(res)]
base = float(rows[0][4])
print(f"study: {study}")
print(f"{'run':<18}{'ranks':>6}{'thr':>5}{'dist':>9}{'wall s':>9}{'speed-up':>10}{'file B':>11}  vs single-process")
for label, r, t, d, wall, b, same in rows:
    print(f"{label:<18}{r:>6}{t:>5}{d:>9}{float(wall):>9.2f}{base/float(wall):>10.2f}{int(b):>11}  {same}")
info = subprocess.run([exe, "validate", study], capture_output=True, text=True).stdout
g = re.search(r"grid: (\d+) row\(s\) x (\d+) points", info)
nrows, row_len = int(g.group(1)), int(g.group(2))
exp = int(re.search(r"expected output: (\d+) bytes", info).group(1))
core_s_row = float(rows[0][4]) / nrows                      # 1 thread, 1 process
raw_row = exp / nrows
file_row = int(rows[0][5]) / nrows
print(f"\nper row ({row_len} points): {core_s_row*1e3:.2f} core-ms, {raw_row/1e3:.1f} kB uncompressed, "
      f"{file_row/1e3:.1f} kB in the file (shuffle + deflate 4)")
for name, b in (("uncompressed", raw_row), ("as stored", file_row)):
    per_core = b / core_s_row                                # bytes/s one core produces
    cores = rate * 1e9 / per_core
    print(f"write rate per core {per_core/1e6:.2f} MB/s {name}; a {rate:g} GB/s file system bounds the "
          f"study at about {cores:,.0f} cores")
PY
echo; echo "per-rank figures:"; cat "$work/ranks.txt"
