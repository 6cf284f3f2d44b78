#!/usr/bin/env bash
# A real single-node Slurm cluster on this machine (Debian slurm-wlm + munge, configuration and
# munge key generated in a temporary folder): munged, slurmctld and slurmd started as root, a
# short study (tests/study/data/mini.yaml, 6 real cases) submitted with tools/slurm/submit_study.sh
# as an array of 2 shards plus a merge job, waited for (sbatch --wait); the merged results must
# equal a local run. The daemons are stopped by PID at the end, also on failure. Skips (exit 77)
# only where Slurm cannot start: not root.
set -euo pipefail
BIN=${1:-build/bin}
V=$(realpath "$BIN/vhmmt")
fail() { echo "FAIL: $*" >&2; exit 1; }
if [ "$(id -u)" -ne 0 ]; then
  echo "SKIP: slurm_slow_test needs root to start munged, slurmctld and slurmd"; exit 77
fi
# The cluster lives in a network namespace of its own (private ports, nothing reachable from
# outside, also inside CI's namespace). glibc's getaddrinfo(AI_ADDRCONFIG), which Slurm uses,
# returns nothing when 127.0.0.1 is the only address: give lo a second one.
if [ -z "${VHMMT_SLURM_NETNS:-}" ] && command -v unshare > /dev/null && unshare -n true 2> /dev/null; then
  exec unshare -n env VHMMT_SLURM_NETNS=1 bash "$0" "$@"
fi
if [ -n "${VHMMT_SLURM_NETNS:-}" ]; then
  ip link set lo up
  ip addr add 127.0.0.2/8 dev lo 2> /dev/null || true
fi
for p in munged slurmctld slurmd sbatch sinfo; do
  command -v "$p" > /dev/null || fail "$p missing: run tools/setup.sh (slurm-wlm, munge)"
done
T=$(mktemp -d /tmp/vhmmt_slurm.XXXXXX)
chmod 700 "$T"
PIDS=()
cleanup() {
  set +e
  [ -f "$T/slurm.conf" ] && SLURM_CONF="$T/slurm.conf" timeout 10 scancel --quiet --full --user=root 2>/dev/null
  for ((i = ${#PIDS[@]} - 1; i >= 0; i--)); do kill "${PIDS[$i]}" 2>/dev/null; done
  for p in "${PIDS[@]}"; do
    for _ in $(seq 1 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$p" 2>/dev/null
  done
  [ "${KEEP:-0}" = 1 ] || rm -rf "$T"
}
trap cleanup EXIT
trap 'exit 1' INT TERM

# munge: a fresh key and private socket
mkdir -p "$T/munge" "$T/state" "$T/spool" "$T/out" && chmod 700 "$T/munge"
dd if=/dev/urandom of="$T/munge/munge.key" bs=1024 count=1 status=none && chmod 400 "$T/munge/munge.key"
SOCK="$T/munge/munge.socket"
munged -F --force --key-file="$T/munge/munge.key" --socket="$SOCK" --pid-file="$T/munge/munged.pid" \
  --log-file="$T/munge/munged.log" --seed-file="$T/munge/munged.seed" > "$T/munge/munged.out" 2>&1 & PIDS+=($!)
for _ in $(seq 1 50); do [ -S "$SOCK" ] && break; sleep 0.1; done
[ -S "$SOCK" ] || fail "munged did not start: $(cat "$T/munge/munged.log" 2>/dev/null)"

# slurm.conf for this host, on ports of our own
HOST=$(hostname -s)
PORT=$((20000 + $$ % 20000))
NODE=$(slurmd -C | head -1 | sed -E 's/RealMemory=([0-9]+)/RealMemory=1000/')
cat > "$T/slurm.conf" <<CONF
ClusterName=vhmmttest
SlurmctldHost=$HOST
SlurmUser=root
SlurmdUser=root
SlurmctldPort=$PORT
SlurmdPort=$((PORT + 1))
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$SOCK
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/slurmctld.log
SlurmdLogFile=$T/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SlurmctldTimeout=30
SlurmdTimeout=30
$NODE State=UNKNOWN
PartitionName=test Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$T/slurm.conf"
slurmctld -D -i -f "$SLURM_CONF" > "$T/slurmctld.out" 2>&1 & PIDS+=($!)
slurmd -D -f "$SLURM_CONF" > "$T/slurmd.out" 2>&1 & PIDS+=($!)
up=0
for _ in $(seq 1 90); do
  if timeout 5 sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed)'; then up=1; break; fi
  for p in "${PIDS[@]}"; do kill -0 "$p" 2>/dev/null || break 2; done  # a daemon died: stop waiting
  sleep 0.5
done
if [ $up != 1 ]; then
  echo "--- slurmctld.log"; tail -20 "$T/slurmctld.log" 2>/dev/null; tail -5 "$T/slurmctld.out"
  echo "--- slurmd.log"; tail -20 "$T/slurmd.log" 2>/dev/null; tail -5 "$T/slurmd.out"
  fail "the Slurm node did not become idle"
fi
echo "slurm up: $(sinfo -h -o '%N %T %c CPUs')"

# the study as an array of 2 shards + merge, waited for
S=$(realpath tests/study/data/mini.yaml)
VHMMT="$V" timeout 900 tools/slurm/submit_study.sh "$S" "$T/out/cluster" 2 --wait || fail "the Slurm jobs failed: $(cat "$T"/out/cluster/slurm/*.out 2>/dev/null | tail -20)"
[ -s "$T/out/cluster/report.html" ] || fail "the merge job wrote no report"
[ "$(ls "$T/out/cluster/shards")" = "$(printf '1\n2')" ] || fail "expected shard folders 1 and 2"
for i in 1 2; do [ "$(ls "$T/out/cluster/shards/$i/results" | wc -l)" = 3 ] || fail "shard $i should hold 3 results"; done

# the same study locally
"$V" study "$S" --out "$T/out/local" --jobs 2 --no-plot -q
for f in results.csv stats.json report/table_conditions.csv report/table_comparisons.csv; do
  cmp "$T/out/local/$f" "$T/out/cluster/$f" || fail "$f: the cluster's merged result differs from the local run"
done
echo "slurm_slow_test: ok (merged == local, $(grep -c ',ok,' "$T/out/cluster/results.csv") cases)"
