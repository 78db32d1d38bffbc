#!/usr/bin/env bash
# Runs the libFuzzer targets of the input parsers (tests/fuzz) for a fixed time each.
#
#   bash scripts/fuzz.sh                      # every target, 20 s each (the CI stage)
#   bash scripts/fuzz.sh study_yaml 600       # one target for 10 minutes (by hand)
#   bash scripts/fuzz.sh all 300 -jobs=2      # extra arguments go to libFuzzer
#
# Targets: robot_yaml study_yaml disk_map targets_csv units disk_scenarios (or all). The executables
# live in the clang sanitizer tree (scripts/sanitize.sh builds it; this script builds
# the missing targets there). Each target's corpus is build-asan/fuzz/TARGET/corpus,
# seeded on every run from the shipped configs and tests/data and kept between runs, so
# a long run by hand goes on where the last one stopped; findings are written next to it
# (crash-*, timeout-*, oom-*, leak-*).
#
# Exit status: 0 when no target found anything; 1 when one did: a crash or sanitizer
# report, an exception other than a well-formed InputError, a broken invariant
# (fuzz::Finding), an input that runs longer than -timeout=5 s (a hang: every parser
# input here is at most 4 KiB) or needs more than 2 GiB, or a fuzzer that does not stop
# by itself within its time plus a margin (killed by `timeout`: a hang that the
# in-process watchdog missed; one killed after its last input, still exiting, only warns).
# Time running out is not a failure: that is how a run ends.
# Turn a finding into a test: fix the parser, copy the input into
# tests/fuzz/regressions/TARGET/ (fuzz_replay_test replays every file there) and add an
# assertion of the error message to the parser's own test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${VCMAP_FUZZ_BUILD:-build-asan}
which=${1:-all}
secs=${2:-20}
shift $(( $# > 2 ? 2 : $# ))
all=(robot_yaml study_yaml disk_map targets_csv units disk_scenarios)
if [ "$which" = "all" ]; then targets=("${all[@]}"); else targets=("$which"); fi
for t in "${targets[@]}"; do
  [[ " ${all[*]} " == *" $t "* ]] || { echo "fuzz: unknown target '$t' (expected one of ${all[*]} or all)" >&2; exit 2; }
done
[[ "$secs" =~ ^[1-9][0-9]*$ ]] || { echo "fuzz: SECONDS must be a positive integer, got '$secs'" >&2; exit 2; }
if [ ! -f "$build/CMakeCache.txt" ]; then
  echo "fuzz: no clang sanitizer tree in $build: run 'bash scripts/sanitize.sh --build-only' first" >&2
  exit 2
fi
cmake --build "$build" -j"$(nproc 2>/dev/null || echo 2)" --target "${targets[@]/#/fuzz_}" >/dev/null

# Seeds: every YAML file for the YAML targets, the CSVs of tests/data/targets, and the
# quantities written in the configs (numbers with their unit suffixes) for the unit parser.
seed() {
  local t=$1 dir=$2
  case "$t" in
    robot_yaml|study_yaml|disk_map|disk_scenarios)
      find configs tests/data -name '*.yaml' -exec cp -t "$dir" {} + ;;
    targets_csv)
      cp tests/data/targets/*.csv "$dir" ;;
    units)
      grep -rhoE '[-+]?[0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)? ?[A-Za-z%*/^.°µ]*[0-9]?' configs tests/data |
        sort -u | head -400 | { i=0; while IFS= read -r q; do printf '%s' "$q" > "$dir/q$i"; i=$((i + 1)); done; } ;;
  esac
}

# A smaller quarantine than ASan's 256 MB keeps the leak check at exit quick; parser
# inputs are small, so use-after-free is still caught within the same input.
export ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1:quarantine_size_mb=64}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
failed=()
for t in "${targets[@]}"; do
  work="$build/fuzz/$t"
  mkdir -p "$work/corpus" "$work/seeds"
  seed "$t" "$work/seeds"
  dict=()
  case "$t" in robot_yaml|study_yaml|disk_map) dict=(-dict=tests/fuzz/yaml.dict) ;; esac
  start=$(date +%s)
  rc=0
  # -timeout: one input running over 5 s is a hang; the outer timeout catches a fuzzer
  # that does not end by itself (its time plus a margin for loading the corpus and the
  # leak check at exit, which a loaded machine can stretch to a minute).
  limit=$(( secs + 60 + secs / 2 ))
  timeout -k 10 "$limit" "$build/tests/fuzz/fuzz_$t" "$work/corpus" "$work/seeds" \
    -max_total_time="$secs" -timeout=5 -max_len=4096 -rss_limit_mb=2048 \
    -artifact_prefix="$work/" -print_final_stats=1 "${dict[@]}" "$@" >"$work/log" 2>&1 || rc=$?
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$work/log" | tail -1)
  cov=$(grep -oE 'cov: [0-9]+' "$work/log" | tail -1 || true)
  echo "fuzz $t: $(( $(date +%s) - start )) s, ${runs:-?} inputs, ${cov:-cov: ?}, corpus $(ls "$work/corpus" | wc -l) files, rc $rc"
  if { [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; } && grep -qE '^Done [0-9]+ runs' "$work/log"; then
    # Killed after its last input ("Done"): slow to exit on a loaded machine, no hang.
    echo "fuzz $t: warning: finished its runs but was still exiting after $limit s (machine load?)"
    rc=0
  fi
  if [ "$rc" -ne 0 ]; then
    { [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; } && echo "fuzz $t: did not stop within $limit s: killed (a hang)"
    tail -n 60 "$work/log"
    ls "$work"/crash-* "$work"/timeout-* "$work"/oom-* "$work"/leak-* 2>/dev/null | sed 's/^/fuzz: finding: /' || true
    failed+=("$t")
  fi
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz: FINDINGS in ${failed[*]} (logs in $build/fuzz/TARGET/log)"
  exit 1
fi
echo "fuzz: no findings (${targets[*]}, ${secs} s each)"
