#!/usr/bin/env bash
# Single-node Slurm check of slurm/pardem.sbatch (as root, Debian: apt-get install -y slurm-wlm munge).
# Starts munged, slurmctld and slurmd on this machine if they are not running (writing a one-node
# /etc/slurm/slurm.conf if there is none), then submits two 2-rank jobs:
#   1. the 20k bed for 100 steps: must end with exit 0 and the summary line;
#   2. a scenario that fails on rank 1 only: must end non-zero, quickly, with "[rank 1] particle 7 left";
#   3. a reduced segregation test, straight through; then the same job stopped by SIGTERM (scancel) after its
#      second checkpoint and submitted again: it must resume and end with the straight run's final state;
#   4. slurm/calibrate.sbatch on a cut-down scenarios/calibration_quick.toml (2 ranks), then submitted again:
#      the second job must run nothing.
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

# 3. a scenario run stopped by SIGTERM (as Slurm does before a time limit) and submitted again
seg=(--quiet --set segregation.dumps=2 --set segregation.dump_mass=1.0 --set 'psd.preset="malartic_9.51-25mm"'
     --set segregation.bucket_diameter=0.1 --set segregation.bucket_height=0.12 --set segregation.drop_height=0.3
     --set 'segregation.bucket_along=[0.0, 0.075]' --set 'walls.3.point=[0.0, 0.15, 0.0]'
     --set 'walls.4.point=[0.5, 0.0, 0.0]' --set decomposition.hi=0.5 --set segregation.surface_depth=0.03
     --set simulation.duration=8.0 --set segregation.min_interval=0.5 --set segregation.max_interval=2.0
     --set output.interval=1.0 --set output.checkpoint_every_steps=2000)
submit() { local log=$1 out=$2; shift 2; sbatch "$@" --ntasks=2 --output="$log" --error="$log" "$here/pardem.sbatch" \
  "$root/scenarios/segregation.toml" "$out" "${seg[@]}"; }
submit straight.log "$work/straight" --wait >/dev/null || { cat straight.log; echo "FAIL: straight scenario job"; exit 1; }
jid=$(submit stopped.log "$work/stopped" --parsable)
for _ in $(seq 600); do [ -f "$work/stopped/checkpoint.prev.h5" ] && break; sleep 0.1; done
[ -f "$work/stopped/checkpoint.prev.h5" ] || { cat stopped.log; echo "FAIL: no second checkpoint"; exit 1; }
scancel --signal=TERM "$jid"
for _ in $(seq 300); do squeue -h -j "$jid" 2>/dev/null | grep -q . || break; sleep 0.2; done
grep -q "pardem: stopped by SIGTERM" stopped.log || { cat stopped.log; echo "FAIL: the job was not stopped by SIGTERM"; exit 1; }
[ ! -f "$work/stopped/results.json" ] || { echo "FAIL: the job ended before the signal"; exit 1; }
submit resumed.log "$work/stopped" --wait >/dev/null || { cat resumed.log; echo "FAIL: resumed scenario job"; exit 1; }
grep -q "pardem: resuming" resumed.log || { cat resumed.log; echo "FAIL: the second job did not resume"; exit 1; }
"$venv/bin/python" - "$work/straight/final.h5" "$work/stopped/final.h5" <<'PY' || exit 1
import sys, h5py, numpy as np
a, b = (h5py.File(p, "r") for p in sys.argv[1:])
bad = [k for k in a if isinstance(a[k], h5py.Dataset) and not np.array_equal(a[k][()], b[k][()])]
if bad:
    sys.exit(f"FAIL: the resumed run differs from the straight one in {bad}")
print(f"slurm: scenario stopped by SIGTERM and resumed by a second job: final state of {a['id'].shape[0]} "
      "particles equal to the straight job's, bit for bit")
PY

# 4. pardem calibrate as a 2-rank task farm (slurm/calibrate.sbatch) on the quick calibration, cut down to tiny
#    specimens; submitted again, it must find every run done and run nothing
cal=(--set 'calibration.overrides=["repose.mass=0.3", "walls.1.radius=0.04", "walls.1.height=0.08", "repose.lift_speed=0.2", "repose.settle_time=0.3", "simulation.duration=4.0", "output.interval=1.0"]'
     --set 'study.mu=[0.15, 0.4]' --set 'study.mu_r=[0.1, 0.4]' --set 'study.mu_r_scan=[0.1, 0.4]'
     --set 'iso.mu_r=[0.1]' --set iso.iterations=1 --set validation.enabled=false)
sbatch --wait --ntasks=2 --output=cal.log --error=cal.log "$here/calibrate.sbatch" \
  "$root/scenarios/calibration_quick.toml" "$work/cal" "${cal[@]}" || { cat cal.log; echo "FAIL: calibrate job"; exit 1; }
"$venv/bin/python" - "$work/cal/calibration.json" <<'PY' || { cat cal.log; exit 1; }
import json, sys
res = json.load(open(sys.argv[1]))
workers = {r.get("worker") for r in res["runs"]}
assert res["sweep"]["farm"] == "2 MPI ranks" and workers == {0, 1}, (res["sweep"]["farm"], workers)
assert res["sweep"]["failed"] == 0 and all(s["mu"] is not None for s in res["specimens"].values())
print(f"slurm: calibrate job ran {res['sweep']['runs']} runs on 2 ranks")
PY
sbatch --wait --ntasks=2 --output=cal2.log --error=cal2.log "$here/calibrate.sbatch" \
  "$root/scenarios/calibration_quick.toml" "$work/cal" "${cal[@]}" || { cat cal2.log; echo "FAIL: calibrate job resubmitted"; exit 1; }
grep -q " 0 run now" cal2.log || { cat cal2.log; echo "FAIL: the resubmitted calibrate job ran runs again"; exit 1; }
echo "slurm: calibrate job resubmitted: every run found done, none repeated"
rm -rf "$work"
