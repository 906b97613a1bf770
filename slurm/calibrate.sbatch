#!/bin/bash
# pardem calibrate as one Slurm job: a task farm, one MPI rank a repose run (serial inside), resumable.
#
#   sbatch slurm/calibrate.sbatch CONFIG.toml OUTDIR [--set section.key=value ...] [--max-runs N]
#   sbatch --ntasks=128 --time=12:00:00 slurm/calibrate.sbatch scenarios/calibration.toml runs/calibration
#
# Submitting the same command again after a time limit (or a node failure) goes on with the sweep: finished
# runs are read from their folders, interrupted ones continue from their checkpoints. See slurm/README.md.
#SBATCH --job-name=pardem-calibrate
#SBATCH --ntasks=64
#SBATCH --cpus-per-task=1
#SBATCH --time=24:00:00
# SIGTERM 5 minutes before the time limit: every rank's run writes its checkpoint and the job ends
#SBATCH --signal=TERM@300
#SBATCH --output=pardem-calibrate-%j.log
#SBATCH --error=pardem-calibrate-%j.log
set -euo pipefail
config=${1:?usage: sbatch calibrate.sbatch CONFIG.toml OUTDIR [--set k=v ...]}
out=${2:?usage: sbatch calibrate.sbatch CONFIG.toml OUTDIR [--set k=v ...]}
shift 2
venv=${PARDEM_VENV:-$SLURM_SUBMIT_DIR/.venv}
export OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 MPLBACKEND=Agg
# compile the kernels once, so the ranks do not all write numba's cache at the same time
"$venv/bin/python" -c "import pardem; pardem.warmup()"
if [ "${PARDEM_LAUNCH:-srun}" = mpiexec ]; then
  exec "$venv/bin/mpiexec" -n "$SLURM_NTASKS" "$venv/bin/python" -m pardem calibrate "$config" --out "$out" "$@"
else
  exec srun --mpi=pmi2 --kill-on-bad-exit=1 "$venv/bin/python" -m pardem calibrate "$config" --out "$out" "$@"
fi
