#!/usr/bin/env bash
# A Slurm cluster of one on loopback: munged, slurmctld and slurmd started here with a
# generated slurm.conf in a temporary folder. A shot goes through `treekit farm submit`, one
# task is cancelled midway, the shot is resumed, and every frame must exist once, equal the
# frame `treekit render` makes alone and the frame of `farm submit --local`. The daemons
# started here are stopped on the way out, whatever happens.
# Usage: slurm_one_node.sh TREEKIT. Exit 77 (skipped) when Slurm or munge is not installed.
set -euo pipefail

treekit=$1
export PATH="$PATH:/usr/sbin:/sbin"
for program in munged slurmctld slurmd sbatch squeue scancel python3; do
  if ! command -v "$program" >/dev/null 2>&1; then
    echo "skipped: $program not found (scripts/bootstrap.sh installs slurm-wlm and munge)"
    exit 77
  fi
done

work=$(mktemp -d "${TMPDIR:-/tmp}/treekit-slurm.XXXXXX")
stop_daemons() {
  for pidfile in "$work/slurmd.pid" "$work/slurmctld.pid" "$work/munge/munged.pid"; do
    if [ -s "$pidfile" ]; then
      pid=$(cat "$pidfile")
      kill "$pid" 2>/dev/null || true
      for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
      kill -9 "$pid" 2>/dev/null || true
    fi
  done
  rm -rf "$work"
}
trap stop_daemons EXIT

fail() { echo "FAIL: $*"; for f in "$work"/*.log; do echo "--- $f"; tail -n 20 "$f"; done; exit 1; }

# A free TCP port on loopback, from a range of our own.
free_port() {
  python3 - "$1" <<'PY'
import socket, sys
start = int(sys.argv[1])
for port in range(start, start + 2000):
    s = socket.socket()
    try:
        s.bind(("127.0.0.1", port))
        s.close()
        print(port)
        break
    except OSError:
        s.close()
PY
}

user=$(id -un)
node=$(hostname -s)
mkdir -m 711 "$work/munge"
mkdir "$work/state" "$work/spool"
head -c 1024 /dev/urandom >"$work/munge/munge.key"
chmod 400 "$work/munge/munge.key"
munged --key-file="$work/munge/munge.key" --socket="$work/munge/munge.socket" \
  --pid-file="$work/munge/munged.pid" --log-file="$work/munged.log" --seed-file="$work/munge/seed" --force
ctld_port=$(free_port $((20000 + $$ % 20000)))
slurmd_port=$(free_port $((ctld_port + 1)))
cat >"$work/slurm.conf" <<CONF
ClusterName=treekit-test
SlurmctldHost=$node(127.0.0.1)
SlurmUser=$user
SlurmdUser=$user
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
AuthType=auth/munge
AuthInfo=socket=$work/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
MpiDefault=none
ReturnToService=2
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
KillWait=10
NodeName=$node NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN
PartitionName=test Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$work/slurm.conf"
slurmctld -i
slurmd
# The state as a string, not piped into grep -q: under pipefail a grep that has matched and
# gone can fail the pipeline with sinfo's SIGPIPE.
for _ in $(seq 100); do
  [[ $(sinfo -h -o %T 2>/dev/null || true) == *idle* ]] && break
  sleep 0.2
done
[[ $(sinfo -h -o %T) == *idle* ]] || fail "the node did not come up"

cd "$work"
"$treekit" grow --species quaking_aspen --seed 2 -o aspen.tree >/dev/null
cat >breeze.json <<'JSON'
{"wind": {"direction": [1, 0.3, 0], "speed": 6}}
JSON
render=(render aspen.tree --forces breeze.json --size 96x72 --samples 1)
frames=0-15

wait_for_job() {
  for _ in $(seq 600); do
    [ -z "$(squeue -h -j "$1" 2>/dev/null)" ] && return 0
    sleep 0.1
  done
  fail "job $1 did not finish"
}

# Submit; cancel the second task once it has made its first frame.
out=$("$treekit" farm submit --frames $frames --chunk 8 "${render[@]}" -o shot/f_%04d.png)
echo "$out"
job=$(sed -n 's/.*Slurm job \([0-9]*\),.*/\1/p' <<<"$out")
[ -n "$job" ] || fail "no job id in: $out"
for _ in $(seq 600); do [ -e shot/f_0008.png ] && break; sleep 0.02; done
[ -e shot/f_0008.png ] || fail "task 1 made no frame"
scancel "${job}_1"
wait_for_job "$job"
status=$("$treekit" farm status shot/f.farm)
echo "$status"
grep -q "missing frames" <<<"$status" || fail "the cancelled task left no frame missing (it finished before the cancel)"
grep -q "tasks to run: 1 " <<<"$status" || fail "expected only task 1 to be unfinished: $status"

# Resume: only the unfinished task is submitted.
out=$("$treekit" farm submit --resume --frames $frames --chunk 8 "${render[@]}" -o shot/f_%04d.png)
echo "$out"
grep -q "1 task (1)" <<<"$out" || fail "resume should submit task 1 alone: $out"
wait_for_job "$(sed -n 's/.*Slurm job \([0-9]*\),.*/\1/p' <<<"$out")"
status=$("$treekit" farm status shot/f.farm)
echo "$status"
grep -q "16 of 16 frames done" <<<"$status" || fail "frames missing after the resume: $status"

# Every frame once, nothing half-written left behind.
[ "$(ls shot | grep -c '^f_[0-9]\{4\}\.png$')" = 16 ] || fail "expected 16 frames: $(ls -a shot)"
leftovers=$(find shot -name '.tk-*' | wc -l)
[ "$leftovers" = 0 ] || fail "temporaries left: $(find shot -name '.tk-*')"

# The same frames from the local runner and from render alone, byte for byte.
"$treekit" farm submit --local --threads 2 --frames $frames --chunk 8 "${render[@]}" -o local/f_%04d.png >/dev/null
for f in $(seq 0 15); do
  name=$(printf 'f_%04d.png' "$f")
  cmp -s "shot/$name" "local/$name" || fail "$name from Slurm and from --local differ"
  time=$(python3 -c "print(repr($f / 24))")
  "$treekit" "${render[@]}" --time "$time" -o alone.png >/dev/null
  cmp -s "shot/$name" alone.png || fail "$name from Slurm differs from render --time $time alone"
done
echo "passed: 16 frames through Slurm (one task cancelled and resumed), --local and render alone agree"
