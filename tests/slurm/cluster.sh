#!/bin/bash
# A one-node SLURM for the tests (tests/it/slurm.rs): munged, slurmctld and slurmd on this
# machine, every file under DIR. Needs root and Debian's slurm-wlm and munge.
#
#   tests/slurm/cluster.sh start DIR   # writes DIR/slurm.conf, starts the daemons, waits
#   tests/slurm/cluster.sh stop DIR    # stops every daemon start started
#
# Clients find the cluster with SLURM_CONF=DIR/slurm.conf. Addresses are 127.0.0.1, so the
# host name need not resolve.
set -euo pipefail
cmd=${1:?usage: cluster.sh start|stop DIR}
DIR=${2:?usage: cluster.sh start|stop DIR}
mkdir -p "$DIR"
DIR=$(cd "$DIR" && pwd)
export SLURM_CONF="$DIR/slurm.conf"

stop() {
  for p in slurmd slurmctld munged; do
    if [[ -f "$DIR/$p.pid" ]]; then
      kill "$(cat "$DIR/$p.pid")" 2>/dev/null || true
      rm -f "$DIR/$p.pid"
    fi
  done
}

case "$cmd" in
  stop) stop; exit 0 ;;
  start) ;;
  *) echo "cluster.sh: unknown command $cmd" >&2; exit 2 ;;
esac

for b in munged slurmctld slurmd sinfo; do
  command -v "$b" >/dev/null || { echo "cluster.sh: $b not found (apt-get install slurm-wlm munge)" >&2; exit 1; }
done
NODE=$(hostname -s)
mkdir -p "$DIR/state" "$DIR/spool" "$DIR/log" "$DIR/munge"
cat > "$SLURM_CONF" <<CONF
ClusterName=vbisweep-test
SlurmctldHost=$NODE(127.0.0.1)
SlurmUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$DIR/munge/munge.socket.2
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
SlurmctldPort=${VBISWEEP_SLURM_PORT:-6917}
SlurmdPort=$(( ${VBISWEEP_SLURM_PORT:-6917} + 1 ))
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=1
MinJobAge=300
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=test Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
CONF

# munged on its own socket, so that a system munged (if any) is left alone.
[[ -f /etc/munge/munge.key ]] || { mungekey --create --keyfile=/etc/munge/munge.key 2>/dev/null || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null; chmod 600 /etc/munge/munge.key; }
munged --force --socket="$DIR/munge/munge.socket.2" --pid-file="$DIR/munged.pid" \
  --log-file="$DIR/log/munged.log" --seed-file="$DIR/munge/munged.seed" 2>>"$DIR/log/munged.err"
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 1 60); do
  if sinfo -h -o %T 2>/dev/null | grep -q idle; then exit 0; fi
  sleep 0.5
done
echo "cluster.sh: the node did not come up; logs in $DIR/log" >&2
tail -n 20 "$DIR"/log/*.log >&2 || true
stop
exit 1
