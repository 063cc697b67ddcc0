#!/usr/bin/env bash
# A real Slurm on this one machine, for the test of the ensemble's job array: starts munged,
# slurmctld and slurmd (Debian's munge and slurm-wlm, as root) with a configuration in a
# scratch folder, runs the command given (with SLURM_CONF set), and stops the daemons on
# every way out.
#   scripts/slurm/one_node.sh DIR COMMAND...
# DIR holds the configuration, the daemons' state and logs (it is made).
set -euo pipefail
dir=$1
shift
mkdir -p "$dir"/{state,spool,munge}
dir=$(cd "$dir" && pwd)
for bin in munged slurmctld slurmd sbatch; do
    command -v "$bin" >/dev/null || { echo "one_node.sh: $bin not found (apt-get install slurm-wlm munge)" >&2; exit 2; }
done
host=$(hostname -s)
cpus=$(nproc)
cat >"$dir/slurm.conf" <<CONF
ClusterName=pipesnake
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
SlurmctldPort=46817
SlurmdPort=46818
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$dir/slurm.conf
# munge: its own key and socket in the scratch folder.
key=$dir/munge/munge.key
[ -f "$key" ] || dd if=/dev/urandom of="$key" bs=1024 count=1 status=none
chmod 0400 "$key"
sock=$dir/munge/munge.socket
munged --key-file="$key" --socket="$sock" --pid-file="$dir/munge/munged.pid" \
    --log-file="$dir/munge/munged.log" --seed-file="$dir/munge/munged.seed" --force
stop() {
    for p in slurmd slurmctld; do
        [ -f "$dir/$p.pid" ] && kill "$(cat "$dir/$p.pid")" 2>/dev/null || true
    done
    [ -f "$dir/munge/munged.pid" ] && kill "$(cat "$dir/munge/munged.pid")" 2>/dev/null || true
    sleep 0.5
}
trap stop EXIT
# Slurm's daemons and clients reach this munged through the socket AuthInfo names.
slurmctld -i
slurmd
# Wait for the node to be idle (at most 60 s).
for _ in $(seq 120); do
    state=$(sinfo -h -N -o %t 2>/dev/null | head -1 || true)
    [ "$state" = idle ] && break
    sleep 0.5
done
[ "$state" = idle ] || { echo "one_node.sh: the node is not idle (state '$state'); logs in $dir" >&2; tail -20 "$dir/slurmd.log" "$dir/slurmctld.log" >&2 || true; exit 1; }
"$@"
