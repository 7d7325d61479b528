#!/usr/bin/env bash
# The bad-input table (issue 16): runs every case of cases.tsv against the dwplan tool and checks
# the contract of docs/design.md "Errors" for each:
#   - exit status 2 (an InputError or a refused option; not a crash, not 1, not CLI11's 10x codes),
#   - stderr holds the case's needle (the file, line, field or value at fault),
#   - no file is left in a new output directory (not even a hidden temporary),
#   - an existing output directory (a marker file, or a previous complete run plus the marker) is
#     left exactly as it was: same listing, modes, sizes, inodes, mtimes and contents.
# Then the one extreme-cost case that is a reported status rather than a bad input (see the end).
#
# Usage: run_cases.sh DWPLAN WORK_DIR [CASE_ID...]   (case ids: run only those, for debugging)
# cases.tsv is the single source of truth; docs/bad_inputs.md is generated from it by
# scripts/bad_input_table.sh.
set -uo pipefail

dwplan=$1
work=$2
shift 2
only=("$@")
here=$(cd "$(dirname "$0")" && pwd)
cases="$here/cases.tsv"

# A previous run's chmod 555 directories must be writable again to be removed.
[ -d "$work" ] && chmod -R u+w "$work"
rm -rf "$work"
mkdir -p "$work/out"
failures=0
fail() {
  echo "FAIL $*" >&2
  failures=$((failures + 1))
}

# Runs dwplan, expecting success (the setup's valid inputs).
setup_run() {
  if ! "$dwplan" "$@" --quiet >"$work/setup.log" 2>&1; then
    echo "setup failed: dwplan $*" >&2
    cat "$work/setup.log" >&2
    exit 1
  fi
}

# A listing of a directory tree with each entry's type, mode, size, inode, modification time and
# content hash: equal before and after a refused run iff the run left the directory exactly as it
# was (a file rewritten with the same bytes has a new inode, the atomic rename's, or a new mtime).
snapshot() {
  (cd "$1" && find . -printf '%p %y %m %s %i %T@\n' | sort &&
    find . -type f -exec sha256sum {} + | sort)
}

# Valid inputs built once: depth-1 fractal chains (5 rooms x 40 samples = 200 states), one with
# another seed (other states), their orthonormal trees, the localized tree of the first, and a
# complete earlier run of chain, tree, plan and solve (the 'previous' state of some cases).
fractal=(--world fractal --depth 1 --samples-per-room 40)
setup_run chain "${fractal[@]}" --out "$work/chain"
setup_run chain "${fractal[@]}" --seed 2 --out "$work/chain_seed2"
setup_run tree --chain "$work/chain" "${fractal[@]}" --basis orthonormal --out "$work/tree"
setup_run tree --chain "$work/chain_seed2" "${fractal[@]}" --seed 2 --basis orthonormal \
  --out "$work/tree_seed2"
setup_run tree --chain "$work/chain" "${fractal[@]}" --out "$work/tree_localized"
setup_run plan --chain "$work/chain" "${fractal[@]}" --tree "$work/tree/tree.dwt" --out "$work/plan"
setup_run solve --chain "$work/chain" "${fractal[@]}" --out "$work/solve"
# A tree file cut in half, and a file that is not a tree at all.
size=$(stat -c %s "$work/tree/tree.dwt")
head -c $((size / 2)) "$work/tree/tree.dwt" >"$work/truncated.dwt"
printf 'not a tree file\n' >"$work/not_a_tree.dwt"
# Inputs no one can read: chmod 000 blocks reads except for root, who gets a directory where a
# file is expected instead (reading it fails with EISDIR for everyone).
unreadable() {  # unreadable NAME VALID_COPY
  if [ "$(id -u)" -ne 0 ]; then
    cp "$2" "$work/$1"
    chmod 000 "$work/$1"
  else
    mkdir "$work/$1"
  fi
}
unreadable unreadable.json "$here/worlds/open.json"
unreadable unreadable.csv "$work/chain/states.csv"
unreadable unreadable_task.json "$here/tasks/goal_right_room.json"
unreadable unreadable_config.json "$here/configs/depth_range.json"
unreadable unreadable.dwt "$work/tree/tree.dwt"

# Prepares the output directory of a case; prints the --out path.
prepare_out() {
  local id=$1 mode=$2 command=$3 out="$work/out/$1"
  case $mode in
    new) ;;
    marker)
      mkdir -p "$out"
      printf 'left by an earlier run\n' >"$out/MARKER"
      ;;
    previous)
      [ -d "$work/$command" ] || {
        echo "cases.tsv: $id: no previous run of '$command'" >&2
        exit 1
      }
      cp -a "$work/$command" "$out"
      printf 'left by an earlier run\n' >"$out/MARKER"
      ;;
    file) printf 'a regular file, not a directory\n' >"$out" ;;
    unwritable)
      # chmod 555 for users; root writes anywhere but in /proc (no file can be created there).
      if [ "$(id -u)" -ne 0 ]; then
        mkdir -p "$out"
        printf 'left by an earlier run\n' >"$out/MARKER"
        chmod 555 "$out"
      else
        out=/proc
      fi
      ;;
    *)
      echo "cases.tsv: $id: unknown output state '$mode'" >&2
      exit 1
      ;;
  esac
  printf '%s' "$out"
}

declare -A seen per_command
count=0
start=$(date +%s%N)
while IFS=$'\t' read -r id command description mode needle arguments; do
  [[ -z "$id" || "$id" == \#* ]] && continue
  [[ -n "${seen[$id]:-}" ]] && {
    echo "cases.tsv: duplicate id $id" >&2
    exit 1
  }
  seen[$id]=1
  [ -n "$arguments" ] || {
    echo "cases.tsv: $id: expected 6 tab-separated fields" >&2
    exit 1
  }
  per_command[$command]=$((${per_command[$command]:-0} + 1))
  if [ ${#only[@]} -gt 0 ] && [[ ! " ${only[*]} " == *" $id "* ]]; then continue; fi
  count=$((count + 1))
  out=$(prepare_out "$id" "$mode" "$command") || exit 1
  before=""
  if [ -d "$out" ] && [ "$out" != /proc ]; then before=$(snapshot "$out"); fi
  [ "$mode" = file ] && before=$(sha256sum "$out")
  expanded=${arguments//@FIX@/$here}
  expanded=${expanded//@WORK@/$work}
  read -r -a argv <<<"$expanded"
  case_start=$(date +%s%N)
  timeout 300 "$dwplan" "$command" "${argv[@]}" --out "$out" --threads 2 \
    >"$work/$id.stdout" 2>"$work/$id.stderr"
  rc=$?
  echo "$id $((($(date +%s%N) - case_start) / 1000000)) ms" >>"$work/timings.txt"
  err=$(cat "$work/$id.stderr")
  what="$id ($command: $description)"
  [ $rc -eq 2 ] || fail "$what: exit status $rc, expected 2; stderr: $err"
  [[ "$err" == *"$needle"* ]] || fail "$what: stderr lacks '$needle': $err"
  case $mode in
    new)
      if [ -e "$out" ] && [ -n "$(find "$out" -mindepth 1 -print -quit)" ]; then
        fail "$what: left files in the new output directory: $(find "$out" -mindepth 1)"
      fi
      ;;
    file)
      [ "$(sha256sum "$out")" = "$before" ] || fail "$what: the file given as --out changed"
      ;;
    *)
      if [ -n "$before" ]; then
        after=$(snapshot "$out")
        [ "$after" = "$before" ] ||
          fail "$what: the existing output directory changed:
$(diff <(echo "$before") <(echo "$after"))"
      fi
      ;;
  esac
done <"$cases"
# Not a bad input: a steep but admissible cost (h q = 600 on the depth-1 chain, within the task's
# bound h |q| <= 700) that the balanced solve does not certify in its 8 rounds (certificate max
# |r| in the hundreds). The input is valid and the solve ran, so `solve` reports the outcome as a
# status rather than refusing: exit 0, summary.json's status not_converged with the certificate,
# a warning on stderr, and only finite numbers in the value files (issue 16, numerics).
if [ ${#only[@]} -eq 0 ]; then
  steep="$work/out/steep_cost"
  "$dwplan" solve --chain "$work/chain" "${fractal[@]}" --task "$here/tasks/extreme_cost.json" \
    --out "$steep" --quiet >"$work/steep_cost.stdout" 2>"$work/steep_cost.stderr"
  rc=$?
  [ $rc -eq 0 ] || fail "steep cost: solve exit status $rc, expected 0: $(cat "$work/steep_cost.stderr")"
  grep -q '^  "status": "not_converged"' "$steep/summary.json" 2>/dev/null ||
    fail "steep cost: summary.json status is not not_converged"
  grep -q 'warning: not_converged' "$work/steep_cost.stderr" ||
    fail "steep cost: no warning on stderr"
  for f in v.csv log_z.csv; do
    [ -s "$steep/$f" ] || fail "steep cost: $f missing"
  done
  if grep -qiE 'nan|inf' "$steep"/*.csv; then fail "steep cost: a value file holds NaN or Inf"; fi
fi

ms=$((($(date +%s%N) - start) / 1000000))
echo "bad-input table: $count cases in $((ms / 1000)).$(printf %03d $((ms % 1000))) s, $failures failure(s)"
[ "$count" -ge 1 ] || fail "no case ran"
# The table covers every subcommand (issue 16: at least 40 cases across all of them).
for command in chain tree plan solve fractal quadrotor; do
  [ "${per_command[$command]:-0}" -ge 1 ] || fail "cases.tsv has no case for dwplan $command"
done
[ ${#seen[@]} -ge 40 ] || fail "cases.tsv has ${#seen[@]} cases, expected at least 40"
[ $failures -eq 0 ] || exit 1
