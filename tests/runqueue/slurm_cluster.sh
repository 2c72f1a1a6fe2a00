#!/usr/bin/env bash
# A single-node Slurm cluster on this machine for the run-queue tests: munged, slurmctld and
# slurmd on localhost, every file (config, key, sockets, spool, state, logs) under DIR, on
# ports of its own, so it touches nothing of a real installation.
#
#   tests/runqueue/slurm_cluster.sh start DIR   # prints SLURM_CONF=DIR/slurm.conf once the node is idle
#   tests/runqueue/slurm_cluster.sh stop DIR    # stops the three daemons (by their pid files)
#
# Needs Debian's slurm-wlm and munge (scripts/deps.sh). Exit 77 when they are not
# installed (the test reports a loud skip), 1 when the cluster does not come up.
set -euo pipefail
cmd=${1:?usage: $0 start|stop DIR}
dir=${2:?usage: $0 start|stop DIR}
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)

stop() {
  for d in slurmd slurmctld munged; do
    if [ -s "$dir/$d.pid" ]; then
      pid=$(cat "$dir/$d.pid")
      kill "$pid" 2>/dev/null || true
      for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
      kill -9 "$pid" 2>/dev/null || true
      rm -f "$dir/$d.pid"
    fi
  done
}

if [ "$cmd" = stop ]; then stop; exit 0; fi
[ "$cmd" = start ] || { echo "usage: $0 start|stop DIR" >&2; exit 2; }

for b in munged mungekey slurmctld slurmd sbatch squeue scontrol; do
  command -v "$b" >/dev/null 2>&1 || [ -x "/usr/sbin/$b" ] || { echo "slurm_cluster: $b not installed (apt-get install slurm-wlm munge)" >&2; exit 77; }
done
export PATH="$PATH:/usr/sbin"
user=$(id -un)
host=$(hostname -s)
cpus=$(nproc)
mem=$(awk '/MemTotal/ {print int($2 / 1024 / 2)}' /proc/meminfo)
# ports of our own: the two daemons' defaults are 6817/6818; take a free pair above them
port=$(python3 - <<'PY'
import socket
for base in range(16817, 17817, 2):
    ok = True
    for p in (base, base + 1):
        s = socket.socket()
        try: s.bind(("127.0.0.1", p))
        except OSError: ok = False
        finally: s.close()
    if ok: print(base); break
PY
)
mkdir -p "$dir/state" "$dir/spool" "$dir/log"
chmod 755 "$dir"

# munge: its own key and socket
if [ ! -s "$dir/munge.key" ]; then
  mungekey --create --keyfile="$dir/munge.key" --bits=1024 2>/dev/null ||
    dd if=/dev/urandom of="$dir/munge.key" bs=128 count=1 status=none
fi
chmod 400 "$dir/munge.key"
munged --socket="$dir/munge.sock" --key-file="$dir/munge.key" --pid-file="$dir/munged.pid" \
  --log-file="$dir/log/munged.log" --seed-file="$dir/munge.seed" --force

cat > "$dir/slurm.conf" <<CONF
# Written by tests/runqueue/slurm_cluster.sh: one node, this machine.
ClusterName=milltwin-test
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
AuthInfo=socket=$dir/munge.sock
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/builtin
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SlurmctldTimeout=30
SlurmdTimeout=30
MinJobAge=600
MaxArraySize=10001
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
CONF
printf "CgroupPlugin=cgroup/v1\nCgroupMountpoint=/sys/fs/cgroup\nCgroupAutomount=no\n" > "$dir/cgroup.conf"
export SLURM_CONF="$dir/slurm.conf"
slurmctld -i -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
# up when the node is idle
for _ in $(seq 150); do
  st=$(sinfo -h -n "$host" -o %t 2>/dev/null || true)
  case "$st" in
    idle*|mix*|alloc*) echo "SLURM_CONF=$SLURM_CONF"; exit 0 ;;
  esac
  sleep 0.2
done
echo "slurm_cluster: the node did not come up (state '${st:-none}'); logs:" >&2
tail -n 20 "$dir/log/slurmctld.log" "$dir/log/slurmd.log" >&2 || true
stop
exit 1
