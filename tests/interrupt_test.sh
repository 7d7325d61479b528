#!/usr/bin/env bash
# SIGINT/SIGTERM during a long run (issue 16): `dwplan chain`, `dwplan tree --out`,
# `dwplan solve` and `dwplan fractal` are started on a problem that takes several seconds, signalled after DELAY
# seconds, and must exit within LIMIT seconds of the signal with status 128 + signal, leaving no
# temporary and no summary.json (the run did not finish) in its output directory.
# Usage: interrupt_test.sh DWPLAN WORK LIMIT_SECONDS [DELAY_SECONDS]
# Prints each run's measured latency (the figure the closing note quotes).
set -euo pipefail
DWPLAN=$1
WORK=$2
LIMIT=$3
DELAY=${4:-1}
rm -rf "$WORK"
mkdir -p "$WORK"

fail() {
  echo "FAIL: $*" >&2
  exit 1
}
now_ms() { echo $(($(date +%s%N) / 1000000)); }

# interrupt NAME SIGNAL ARGS...: runs dwplan ARGS --out WORK/NAME, sends SIGNAL after DELAY s.
interrupt() {
  local name=$1 signal=$2
  shift 2
  local out="$WORK/$name"
  "$DWPLAN" "$@" --out "$out" --quiet > "$out.log" 2>&1 &
  local pid=$!
  sleep "$DELAY"
  kill -0 "$pid" 2> /dev/null || fail "$name finished within ${DELAY} s; make its problem larger"
  local t0 rc=0 t1
  t0=$(now_ms)
  kill -s "$signal" "$pid"
  wait "$pid" || rc=$?
  t1=$(now_ms)
  local expected=$((128 + $(kill -l "$signal")))
  [[ $rc == "$expected" ]] || fail "$name: exit $rc after SIG$signal, expected $expected: $(cat "$out.log")"
  local latency=$((t1 - t0))
  [[ $latency -le $((LIMIT * 1000)) ]] || fail "$name: exit ${latency} ms after SIG$signal (limit ${LIMIT} s)"
  if [[ -d $out ]]; then
    [[ -z $(find "$out" -name '.*.tmp.*') ]] || fail "$name: temporaries left: $(ls -a "$out")"
    [[ ! -e $out/summary.json ]] || fail "$name: an interrupted run left summary.json"
  fi
  echo "$name: SIG$signal after ${DELAY} s: exit $rc in ${latency} ms"
}

# Saved chains for tree (2,500 states: its localized tree takes ~6 s) and solve (62,500 states:
# the balanced rounds take ~5-10 s; at 12,500 states they took 3 s on a loaded machine but
# under 1 s on an idle one, which finished before the signal).
"$DWPLAN" chain --world fractal --depth 2 --out "$WORK/chain2" --quiet > /dev/null
"$DWPLAN" chain --world fractal --depth 4 --out "$WORK/chain4" --quiet > /dev/null
interrupt chain INT chain --world fractal --depth 5
interrupt tree INT tree --chain "$WORK/chain2" --depth 2
interrupt tree_term TERM tree --chain "$WORK/chain2" --depth 2
interrupt solve INT solve --chain "$WORK/chain4" --depth 4 --balanced on
interrupt fractal INT fractal --depth 2 --runs 10
echo "interrupt: all runs exited in time"
