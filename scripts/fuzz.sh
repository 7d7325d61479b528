#!/usr/bin/env bash
# Runs the libFuzzer targets of tests/fuzz (docs/fuzzing.md) for a bounded time each, one after
# the other (one process at a time):
#   1. installs clang-14 and its fuzzing runtime (libclang-rt-14-dev) with apt-get if missing,
#   2. configures and builds the `fuzz` preset (clang, -fsanitize=fuzzer,address,undefined),
#   3. runs each target from its seed corpus (tests/fuzz/corpus/<target>/) and regression inputs;
#      a crash, leak, timeout, out-of-memory or sanitizer report is written to
#      tests/fuzz/regressions/<target>/ (libFuzzer's crash-/leak-/timeout-/oom- files) — fix the
#      parser, then rename the file to bad_<what>.<ext> (the replay test checks it is refused),
#   4. prints per target: executions, seconds, final cov/ft, corpus size, findings.
# Usage: scripts/fuzz.sh [-t SECONDS] [-r RUNS] [-b BUILD_DIR] [TARGET...]
#   -t  seconds per target (default $FUZZ_SECONDS or 600)
#   -r  stop a target after this many executions (default $FUZZ_RUNS or unlimited); a target
#       stops at whichever of -t and -r comes first
#   -b  build directory (default $FUZZ_BUILD_DIR or build/fuzz)
#   TARGET  world_json task_json fractal_config state_file matrix_market tree_file (default all)
# The grown corpora are kept in BUILD_DIR/fuzz_work/<target>/ (not committed; rerunning resumes
# from them). Exit status 1 if any target had a finding.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

seconds=${FUZZ_SECONDS:-600}
runs=${FUZZ_RUNS:--1}
build=${FUZZ_BUILD_DIR:-build/fuzz}
while getopts "t:r:b:h" opt; do
  case $opt in
    t) seconds=$OPTARG ;;
    r) runs=$OPTARG ;;
    b) build=$OPTARG ;;
    *) sed -n '2,20p' "$0"; exit 2 ;;
  esac
done
shift $((OPTIND - 1))
all=(world_json task_json fractal_config state_file matrix_market tree_file)
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=("${all[@]}")
for t in "${targets[@]}"; do
  [[ " ${all[*]} " == *" $t "* ]] || { echo "fuzz.sh: unknown target '$t' (${all[*]})" >&2; exit 2; }
done

# Longest input per format: JSON and text files a few KB (the seeds are smaller); the tree file
# must hold the whole depth-1 seed tree.
declare -A max_len=([world_json]=8192 [task_json]=4096 [fractal_config]=4096 [state_file]=4096
                    [matrix_market]=4096 [tree_file]=65536)

# 1. The compiler and libFuzzer's runtime (Debian: clang-14, libclang-rt-14-dev).
if ! command -v clang++-14 >/dev/null ||
   ! compgen -G "/usr/lib/llvm-14/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a" >/dev/null; then
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  $sudo apt-get update
  $sudo apt-get install -y --no-install-recommends clang-14 libclang-rt-14-dev
fi

# 2. Configure and build the fuzz preset (only the fuzz targets and the libraries they need).
cmake --preset fuzz -B "$build" >/dev/null
cmake --build "$build" -j "$(nproc)" --target "${targets[@]/#/fuzz_}"

# 3. Run each target, one at a time.
work="$build/fuzz_work"
summary=()
status=0
for t in "${targets[@]}"; do
  corpus="$work/$t"
  regressions="$root/tests/fuzz/regressions/$t"
  mkdir -p "$corpus" "$regressions"
  before=$(find "$regressions" -maxdepth 1 -type f | wc -l)
  dict=()
  [ -f "tests/fuzz/dict/$t.dict" ] && dict=(-dict="tests/fuzz/dict/$t.dict")
  log="$work/$t.log"
  echo "=== fuzz_$t: up to ${seconds} s, runs ${runs}, log $log"
  start=$(date +%s)
  set +e
  "$build/tests/fuzz/fuzz_$t" "$corpus" "tests/fuzz/corpus/$t" "$regressions" "${dict[@]}" \
    -max_total_time="$seconds" -runs="$runs" -max_len="${max_len[$t]}" -timeout=10 \
    -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$regressions/" >"$log" 2>&1
  rc=$?
  set -e
  elapsed=$(($(date +%s) - start))
  execs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$log" | tail -1 | awk '{print $2}')
  [ -z "$execs" ] && execs=$(grep -Eo '^#[0-9]+' "$log" | tail -1 | tr -d '#')  # after a crash
  covft=$(grep -Eo 'cov: [0-9]+ ft: [0-9]+' "$log" | tail -1)
  size=$(find "$corpus" -maxdepth 1 -type f | wc -l)
  after=$(find "$regressions" -maxdepth 1 -type f | wc -l)
  findings=$((after - before))
  what=""
  if [ $rc -ne 0 ] || [ $findings -ne 0 ]; then
    status=1
    what=$(grep -m1 -E '^SUMMARY: |ERROR: libFuzzer|==ERROR' "$log" || echo "exit status $rc")
  fi
  summary+=("$(printf '%-15s %12s %6ss  %-20s %7s  %s %s' "$t" "${execs:-?}" "$elapsed" \
    "${covft:-cov: ? ft: ?}" "$size" "$findings" "$what")")
done

# 4. The figures.
echo
printf '%-15s %12s %7s  %-20s %7s  %s\n' target executions time "coverage" corpus findings
for line in "${summary[@]}"; do echo "$line"; done
exit $status
