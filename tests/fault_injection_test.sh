#!/usr/bin/env bash
# Fault injection in the output layer (issue 16; the hook of dwplan/io/atomic_output.hpp).
# Usage: fault_injection_test.sh DWPLAN WORK SEED
#
# On a 200-state chain, `dwplan tree --basis orthonormal --out D` runs over a previous complete
# output of D (a tree of another eps, so its bytes and size differ) while the hook
#   - fails one output operation (DWPLAN_FAULT_WRITE=n: a full disk at a write, the fsync or the
#     rename of tree.dwt or summary.json): exit 2, a message naming the file, every file under its
#     final name the previous one (byte comparison) or the complete new one (the size of a
#     reference run's — tree files hold their build times, so bytes differ between runs — and read
#     back by `dwplan plan --tree`, which checks the checksum), no temporary left;
#   - raises SIGKILL before operation n for seeded n (DWPLAN_FAULT_KILL=n): the same property for
#     the final names (a hidden temporary may stay), and the next run removes the temporary and
#     writes the new files;
#   - raises SIGINT in the middle of tree.dwt (DWPLAN_FAULT_KILL=n:INT): exit 130, the previous
#     files, no temporary.
set -euo pipefail
DWPLAN=$1
WORK=$2
SEED=$3
rm -rf "$WORK"
mkdir -p "$WORK"

fail() {
  echo "FAIL: $*" >&2
  exit 1
}
run() {  # run EXPECTED_RC LOG ARGS...: dwplan ARGS with its exit status checked
  local expected=$1 log=$2
  shift 2
  local rc=0
  { "$DWPLAN" "$@" > "$log.out" 2> "$log.err"; } 2> /dev/null || rc=$?
  [[ $rc == "$expected" ]] || fail "dwplan $*: exit $rc, expected $expected; stderr: $(cat "$log.err")"
}
temporaries() { find "$1" -name '.*.tmp.*' | wc -l; }

SOURCE=(--chain "$WORK/chain" --depth 1 --samples-per-room 40 --basis orthonormal --quiet)
run 0 "$WORK/chain" chain --world fractal --depth 1 --samples-per-room 40 --quiet --out "$WORK/chain"
run 0 "$WORK/new" tree "${SOURCE[@]}" --out "$WORK/new"  # the reference new output
run 0 "$WORK/old" tree "${SOURCE[@]}" --eps 1e-3 --out "$WORK/old"  # the previous output
size() { stat -c %s "$1"; }
NEW_SIZE=$(size "$WORK/new/tree.dwt")
[[ $NEW_SIZE != "$(size "$WORK/old/tree.dwt")" ]] || fail "the two reference trees have one size"
# complete_new FILE: FILE is a whole new tree: the reference's size, and it loads (checksum).
complete_new() {
  [[ $(size "$1") == "$NEW_SIZE" ]] || return 1
  run 0 "$1.check" plan --chain "$WORK/chain" --depth 1 --samples-per-room 40 --quiet \
    --tree "$1" --out "$1.check"
}

# The operations of one run, as the hook numbers them.
DWPLAN_FAULT_LOG=1 run 0 "$WORK/log" tree "${SOURCE[@]}" --out "$WORK/log"
mapfile -t OPS < <(grep -o 'output operation [0-9]*: [a-z]* .*' "$WORK/log.err")
N=${#OPS[@]}
op_of() {  # op_of KIND NAME [first|last]: the number of the first/last KIND operation on NAME
  local kind=$1 name=$2 which=${3:-first} found=0
  for line in "${OPS[@]}"; do
    if [[ $line =~ ^output\ operation\ ([0-9]+):\ $kind\ .*$name ]]; then
      found=${BASH_REMATCH[1]}
      [[ $which == first ]] && break
    fi
  done
  echo "$found"
}
TREE_WRITE1=$(op_of write tree.dwt first)
TREE_WRITE_LAST=$(op_of write tree.dwt last)
TREE_FSYNC=$(op_of fsync tree.dwt)
TREE_RENAME=$(op_of rename tree.dwt)
SUMMARY_WRITE=$(op_of write summary.json)
SUMMARY_FSYNC=$(op_of fsync summary.json)
SUMMARY_RENAME=$(op_of rename summary.json)
[[ $TREE_WRITE1 -ge 1 && $TREE_WRITE_LAST -gt $TREE_WRITE1 && $SUMMARY_RENAME == "$N" ]] ||
  fail "unexpected operations: ${OPS[*]}"
echo "one run: $N output operations (tree.dwt writes $TREE_WRITE1-$TREE_WRITE_LAST, fsync" \
  "$TREE_FSYNC, rename $TREE_RENAME; summary.json $SUMMARY_WRITE-$SUMMARY_RENAME)"

fresh() {  # fresh DIR: DIR holds the previous complete output
  rm -rf "$1"
  cp -a "$WORK/old" "$1"
}
# expect_final DIR N: after a fault at operation N, each final name holds the previous file when
# its rename is N or later, else the complete new one.
expect_final() {
  local dir=$1 n=$2
  if [[ $n -le $TREE_RENAME ]]; then
    cmp -s "$dir/tree.dwt" "$WORK/old/tree.dwt" || fail "operation $n: tree.dwt is not the previous file"
  else
    complete_new "$dir/tree.dwt" || fail "operation $n: tree.dwt is not the complete new file"
  fi
  if [[ $n -le $SUMMARY_RENAME ]]; then
    cmp -s "$dir/summary.json" "$WORK/old/summary.json" ||
      fail "operation $n: summary.json is not the previous file"
  fi
}

# A failing write, fsync or rename: exit 2 naming the file, previous files kept, no temporary.
for n in "$TREE_WRITE1" $(((TREE_WRITE1 + TREE_WRITE_LAST) / 2)) "$TREE_FSYNC" "$TREE_RENAME" \
  "$SUMMARY_WRITE" "$SUMMARY_FSYNC" "$SUMMARY_RENAME"; do
  D="$WORK/fail_$n"
  fresh "$D"
  DWPLAN_FAULT_WRITE=$n run 2 "$D" tree "${SOURCE[@]}" --out "$D"
  name=tree.dwt
  [[ $n -gt $TREE_RENAME ]] && name=summary.json
  grep -q "$D/$name" "$D.err" || fail "operation $n: the error does not name $D/$name: $(cat "$D.err")"
  grep -Eq "No space left on device|cannot move" "$D.err" || fail "operation $n: no reason: $(cat "$D.err")"
  expect_final "$D" "$n"
  [[ $(temporaries "$D") == 0 ]] || fail "operation $n: a temporary was left: $(ls -a "$D")"
  echo "DWPLAN_FAULT_WRITE=$n: exit 2, $(head -c 160 "$D.err")"
done

# SIGKILL before seeded operations (and the first, the tree's rename and the last).
POINTS=(1 "$TREE_RENAME" "$N")
state=$SEED
for _ in 1 2 3 4 5; do
  state=$(((state * 6364136223846793005 + 1442695040888963407) & 0x7fffffffffffffff))
  POINTS+=($((state % N + 1)))
done
for n in "${POINTS[@]}"; do
  D="$WORK/kill_$n"
  fresh "$D"
  DWPLAN_FAULT_KILL=$n run 137 "$D" tree "${SOURCE[@]}" --out "$D"
  expect_final "$D" "$n"
  left=$(temporaries "$D")
  # The next run into the same directory removes the stale temporary and writes the new files.
  run 0 "$D.rerun" tree "${SOURCE[@]}" --out "$D"
  [[ $(size "$D/tree.dwt") == "$NEW_SIZE" ]] || fail "rerun after a kill at $n: tree.dwt differs"
  [[ $(temporaries "$D") == 0 ]] || fail "rerun after a kill at $n: stale temporaries: $(ls -a "$D")"
  echo "DWPLAN_FAULT_KILL=$n (seed $SEED): killed, final names complete, $left stale temporary" \
    "removed by the next run"
done

# SIGINT in the middle of tree.dwt: the handler removes the temporary, exit 130.
n=$(((TREE_WRITE1 + TREE_WRITE_LAST) / 2))
D="$WORK/int_$n"
fresh "$D"
DWPLAN_FAULT_KILL=$n:INT run 130 "$D" tree "${SOURCE[@]}" --out "$D"
expect_final "$D" "$n"
[[ $(temporaries "$D") == 0 ]] || fail "SIGINT at $n: a temporary was left: $(ls -a "$D")"
echo "DWPLAN_FAULT_KILL=$n:INT: exit 130, previous files, no temporary"
echo "fault injection: all cases passed"
