#!/bin/bash
# Two real processes over LCM udpm (ttl=0) with `vhmmt netem` between them, inside a private
# network namespace (nothing leaves this host; lo only): one-way delay within 2 ms of 0, 500 and
# 1000 ms, per-direction settings, loss within 2 points of the configured rate over 10,000
# messages, and an LCM log recorded, replayed by lcm-logplayer and received again.
# Usage: netem_udpm_slow_test.sh BUILD_BIN_DIR   (run from the repo root; needs root for unshare)
set -euo pipefail
BIN=$(cd "${1:?build/bin directory}" && pwd)
SELF=$(cd "$(dirname "$0")" && pwd)/$(basename "$0")

if [ -z "${VHMMT_NETNS:-}" ]; then
  export VHMMT_NETNS=1
  exec unshare -n sh -c 'ip link set lo up; ip route add 224.0.0.0/4 dev lo; exec bash "$0" "$1"' "$SELF" "$BIN"
fi

# --- inside the namespace: refuse to run anywhere with a real interface
if [ "$(ip -o link show | wc -l)" -ne 1 ]; then
  echo "FAIL: not in a private network namespace (interfaces: $(ip -o link show | awk -F': ' '{print $2}' | tr '\n' ' '))"
  exit 1
fi

V="$BIN/vhmmt"
A='udpm://239.255.76.67:7667?ttl=0'   # expert side
F='udpm://239.255.76.68:7668?ttl=0'   # follower side
W=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$W"' EXIT
fails=0

wait_file() {  # wait until a ready file exists (processes subscribe before traffic starts)
  for _ in $(seq 1 400); do [ -e "$1" ] && return 0; sleep 0.025; done
  echo "FAIL: $1 never appeared"; return 1
}

# probe NAME FROM_URL TO_URL CHANNEL COUNT RATE NETEM_ARGS... -> $W/NAME.json and netem stats
# (RECV_ARGS / SEND_ARGS add options to the two linkprobe ends)
RECV_ARGS=""; SEND_ARGS=""
probe() {
  local name=$1 from=$2 to=$3 chan=$4 count=$5 rate=$6; shift 6
  rm -f "$W"/*.ready
  "$V" netem --from "$A" --to "$F" "$@" --ready-file "$W/n.ready" > "$W/$name.netem" 2> "$W/$name.netem.err" &
  local npid=$!
  "$V" linkprobe recv --url "$to" --channel "$chan" --count "$count" --idle-s 1.0 --timeout-s 60 \
       --ready-file "$W/r.ready" --json "$W/$name.json" $RECV_ARGS > "$W/$name.recv" &
  local rpid=$!
  wait_file "$W/n.ready"; wait_file "$W/r.ready"
  "$V" linkprobe send --url "$from" --channel "$chan" --count "$count" --rate-hz "$rate" $SEND_ARGS > /dev/null
  wait $rpid || true
  kill -TERM $npid; wait $npid || true
  echo "[$name] $(cat "$W/$name.recv")"
  echo "[$name] $(cat "$W/$name.netem")"
}

# check NAME FIELD EXPECTED TOL
check() {
  local v
  v=$(python3 -c "import json,sys; d=json.load(open('$W/$1.json')); print(eval('d'+sys.argv[1]))" "$2")
  if python3 -c "import sys; sys.exit(0 if abs(float('$v') - $3) <= $4 else 1)"; then
    echo "ok   $1 $2 = $v (expected $3 +- $4)"
  else
    echo "FAIL $1 $2 = $v (expected $3 +- $4)"; fails=$((fails + 1))
  fi
}

for d in 0 500 1000; do
  probe "delay$d" "$A" "$F" GOAL_POSE 2000 2000 --delay-ms "$d"
  check "delay$d" "['delay_ms']['median']" "$d" 2
  check "delay$d" "['delay_ms']['mean']" "$d" 5   # the mean carries scheduling tails of a loaded machine
  check "delay$d" "['loss']" 0 0.005
done

# per-direction: follower to expert 300 ms while expert to follower stays at 0 (ROBOT_STATE is f2e)
probe f2e "$F" "$A" ROBOT_STATE 1000 2000 --delay-ms-e2f 0 --delay-ms-f2e 300
check f2e "['delay_ms']['median']" 300 2
check f2e "['loss']" 0 0.005

# loss over 10,000 messages at 5 kHz: random, then bursty (Gilbert-Elliott, mean burst 4)
probe loss10 "$A" "$F" GOAL_POSE 10000 5000 --loss 0.10 --seed 7
check loss10 "['loss']" 0.10 0.02
probe burst "$A" "$F" GOAL_POSE 10000 5000 --loss 0.05 --burst 4 --seed 7
check burst "['loss']" 0.05 0.02

# faulty goals from a real process cross netem (100 ms) and are rejected and counted by the
# follower's GoalValidator: every 10th of 1600 is faulty, 8 kinds in turn -> 20 of each
RECV_ARGS="--validate --expected-delay-ms 100 --max-age-ms 50"; SEND_ARGS="--faults 10"
probe faults "$A" "$F" GOAL_POSE 1600 2000 --delay-ms 100
RECV_ARGS=""; SEND_ARGS=""
check faults "['accepted']" 1440 0
for r in stale nonfinite quaternion workspace jump sequence; do check faults "['rejected']['$r']" 20 0; done
check faults "['rejected']['corrupt']" 40 0   # truncated + bad fingerprint

# log: record the follower side, replay it with lcm-logplayer onto udpm, receive it again
rm -f "$W"/*.ready
"$V" lcmlog record --url "$F" --out "$W/run.lcm" --channels 'GOAL_POSE' --ready-file "$W/l.ready" > "$W/rec.out" &
lpid=$!
probe logged "$A" "$F" GOAL_POSE 500 1000 --delay-ms 10
wait_file "$W/l.ready"
kill -TERM $lpid; wait $lpid || true
cat "$W/rec.out"
"$V" lcmlog info "$W/run.lcm"
rm -f "$W"/*.ready
"$V" linkprobe recv --url "$A" --count 500 --idle-s 1.5 --timeout-s 30 --ready-file "$W/r.ready" \
     --json "$W/replay.json" > "$W/replay.recv" &
rpid=$!
wait_file "$W/r.ready"
if lcm-logplayer --lcm-url="$A" "$W/run.lcm"; then echo "ok   lcm-logplayer replayed the log"; else
  echo "FAIL lcm-logplayer"; fails=$((fails + 1)); fi
wait $rpid || true
cat "$W/replay.recv"
check replay "['received']" 500 0

if [ "$fails" -ne 0 ]; then echo "$fails check(s) failed"; exit 1; fi
echo "all netem/udpm checks passed"
