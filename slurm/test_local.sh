#!/usr/bin/env bash
# Single-node Slurm check of slurm/pardem.sbatch (as root, Debian: apt-get install -y slurm-wlm munge).
# Starts munged, slurmctld and slurmd on this machine if they are not running (writing a one-node
# /etc/slurm/slurm.conf if there is none), then submits two 2-rank jobs:
#   1. the 20k bed for 100 steps: must end with exit 0 and the summary line;
#   2. a scenario that fails on rank 1 only: must end non-zero, quickly, with "[rank 1] particle 7 left".
# Usage: PARDEM_VENV=/path/to/.venv bash slurm/test_local.sh
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd); root=$(dirname "$here")
venv=${PARDEM_VENV:-$root/.venv}
bench=${PARDEM_BENCH_DIR:-$(dirname "$root")/shared/bench}
host=$(hostname)
if [ ! -f /etc/slurm/slurm.conf ]; then
  cpus=$(nproc)
  mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
  cat > /etc/slurm/slurm.conf <<CONF
ClusterName=local
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
fi
if ! pgrep -x munged >/dev/null; then
  [ -f /etc/munge/munge.key ] || /usr/sbin/mungekey -c
  mkdir -p /run/munge; chown -R munge:munge /etc/munge /run/munge /var/lib/munge /var/log/munge
  su -s /bin/sh munge -c /usr/sbin/munged
fi
pgrep -x slurmctld >/dev/null || /usr/sbin/slurmctld
pgrep -x slurmd >/dev/null || /usr/sbin/slurmd
for _ in $(seq 30); do sinfo -h -o %t 2>/dev/null | grep -q idle && break; sleep 1; done
work=$(mktemp -d); cd "$work"
cp "$root/tests/data/fail_on_rank1.toml" fail.toml
export PARDEM_VENV=$venv PYTHONPATH=$root${PYTHONPATH:+:$PYTHONPATH}
sbatch --wait --ntasks=2 --output=ok.log --error=ok.log "$here/pardem.sbatch" "$bench/bed_20k.toml" "$work/out" \
  --set simulation.duration=0.005 --set output.interval=0.005 --quiet
grep -q "pardem: 20000 particles, 100 steps" ok.log || { cat ok.log; echo "FAIL: good job"; exit 1; }
t0=$(date +%s)
if sbatch --wait --ntasks=2 --output=fail.log --error=fail.log "$here/pardem.sbatch" fail.toml "$work/outf"; then
  cat fail.log; echo "FAIL: the failing job ended with exit 0"; exit 1
fi
grep -q "pardem: error: \[rank 1\] particle 7 left the domain on rank 1" fail.log || { cat fail.log; echo "FAIL: message"; exit 1; }
echo "slurm: good job passed; failing job ended non-zero in $(( $(date +%s) - t0 )) s with the rank's message"
rm -rf "$work"
