#!/usr/bin/env bash
# Fuzzes every reader of input files for a set time (README, "Fuzzing and sanitizers").
#   scripts/fuzz.sh [SECONDS] [TARGET...]     # default: 60 s for each of the five targets
# Builds the `fuzz` preset (clang 16, ASan + UBSan; scripts/install-deps.sh installs clang), then
# runs each target in one process (one core) from its seeds. What a target finds (a crash, a sanitizer report,
# a timeout above 10 s, memory above 2 GB) is written to fuzz/regressions/TARGET/, which CI
# replays: fix the reader, or move the input to fuzz/open/TARGET/ and report it. New coverage
# accumulates in build/fuzz/corpus/TARGET/, kept between runs; logs go to build/fuzz/logs/.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=${1:-60}
[[ $seconds =~ ^[1-9][0-9]*$ ]] || { echo "fuzz.sh: error: SECONDS must be a positive integer, got '$seconds'" >&2; exit 2; }
shift $(($# > 0 ? 1 : 0))
all=(fuzz_scene_json fuzz_obj fuzz_gltf fuzz_dlref fuzz_params)
targets=("${@:-${all[@]}}")
for t in "${targets[@]}"; do
  [[ " ${all[*]} " == *" $t "* ]] || { echo "fuzz.sh: error: unknown target '$t' (expected one of: ${all[*]})" >&2; exit 2; }
done

cmake --preset fuzz >/dev/null
cmake --build --preset fuzz
build=build/fuzz
mkdir -p "$build/logs"

export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
found=0
printf '%-16s %12s %10s %8s  %s\n' target executions exec/s corpus findings
for t in "${targets[@]}"; do
  corpus=$build/corpus/$t
  regressions=fuzz/regressions/$t
  mkdir -p "$corpus" "$regressions"
  # The seed folders CMake lists for the target (fuzz/CMakeLists.txt); libFuzzer adds new
  # inputs to the first folder only, the build's corpus.
  mapfile -t seeds < "$build/fuzz/$t.seeds"
  dict=()
  [ -f "fuzz/dict/$t.dict" ] && dict=("-dict=fuzz/dict/$t.dict")
  before=$(find "$regressions" -type f | wc -l)
  log=$build/logs/$t.log
  rc=0
  "$build/fuzz/$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
    -print_final_stats=1 -artifact_prefix="$regressions/" "${dict[@]}" \
    "$corpus" "${seeds[@]}" > "$log" 2>&1 || rc=$?
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || echo '?')
  speed=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || echo '?')
  size=$(find "$corpus" -type f | wc -l)
  new=$(($(find "$regressions" -type f | wc -l) - before))
  if ((rc != 0 || new > 0)); then
    found=1
    printf '%-16s %12s %10s %8s  %s\n' "$t" "$runs" "$speed" "$size" "exit $rc, $new new in $regressions (log: $log)"
  else
    printf '%-16s %12s %10s %8s  %s\n' "$t" "$runs" "$speed" "$size" none
  fi
done
exit "$found"
