#!/bin/bash
# pardem batch job for Slurm: one MPI rank per core, slabs along the scenario's decomposition.axis.
#
#   sbatch slurm/pardem.sbatch SCENARIO.toml OUTDIR [--set section.key=value ...]
#
# Edit the #SBATCH lines for your cluster (partition, account, time). See slurm/README.md.
#SBATCH --job-name=pardem
#SBATCH --ntasks=64
#SBATCH --cpus-per-task=1
#SBATCH --time=24:00:00
# SIGTERM to the ranks 5 minutes before the time limit: pardem writes a checkpoint and stops; submitting the
# same command again continues the run (see slurm/README.md)
#SBATCH --signal=TERM@300
#SBATCH --output=pardem-%j.log
#SBATCH --error=pardem-%j.log
set -euo pipefail
scenario=${1:?usage: sbatch pardem.sbatch SCENARIO.toml OUTDIR [--set k=v ...]}
out=${2:?usage: sbatch pardem.sbatch SCENARIO.toml OUTDIR [--set k=v ...]}
shift 2
# the venv made by README's install command; PARDEM_VENV overrides
venv=${PARDEM_VENV:-$SLURM_SUBMIT_DIR/.venv}
export OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1
# compile the kernels once on one rank, so the ranks do not all write numba's cache at the same time
"$venv/bin/python" -c "import pardem; pardem.warmup()"
# PARDEM_LAUNCH=mpiexec uses the venv's MPICH launcher inside the allocation instead of srun
if [ "${PARDEM_LAUNCH:-srun}" = mpiexec ]; then
  exec "$venv/bin/mpiexec" -n "$SLURM_NTASKS" "$venv/bin/python" -m pardem run "$scenario" --out "$out" "$@"
else
  exec srun --mpi=pmi2 --kill-on-bad-exit=1 "$venv/bin/python" -m pardem run "$scenario" --out "$out" "$@"
fi
