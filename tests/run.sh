#!/usr/bin/env bash
# pardem's whole test suite: the serial tests, then the MPI tests on 2 ranks, then those on 3 and 4 ranks.
# Usage: bash tests/run.sh   (from the repository root, after the install command of README.md)
# PARDEM_PYTHON selects the interpreter (default: .venv/bin/python); its venv provides mpiexec (MPICH wheel).
# Where Slurm is installed (Debian: apt-get install slurm-wlm munge; .ci/run does it) and we are root, the
# batch template slurm/pardem.sbatch is also run on a single-node Slurm that slurm/test_local.sh starts.
set -euo pipefail
cd "$(dirname "$0")/.."
py=${PARDEM_PYTHON:-.venv/bin/python}
bindir=$(dirname "$py")
mpiexec=${PARDEM_MPIEXEC:-$bindir/mpiexec}
"$py" -m pytest -q tests --ignore=tests/mpi --ignore=tests/mpi_ranks -p no:cacheprovider
if [ -d tests/mpi ] && ls tests/mpi/test_*.py >/dev/null 2>&1; then
  # every rank runs the same tests; a failing rank aborts the job (tests/mpi_session.py), and timeout ends a hang
  timeout 900 "$mpiexec" -n 2 "$py" -m pytest -q tests/mpi -p no:cacheprovider --timeout=300
fi
if [ -d tests/mpi_ranks ] && ls tests/mpi_ranks/test_*.py >/dev/null 2>&1; then
  # a rank with neighbours on both sides (tests/mpi_ranks/conftest.py); with more ranks than cores MPICH
  # oversubscribes them (5-50 s per rank count on 2 cores, depending on what else runs there)
  for n in 3 4; do
    timeout 420 "$mpiexec" -n "$n" "$py" -m pytest -q tests/mpi_ranks -p no:cacheprovider --timeout=300
  done
fi
if command -v sbatch >/dev/null && [ "$(id -u)" = 0 ]; then
  PARDEM_VENV=$(cd "$bindir/.." && pwd) timeout 600 bash slurm/test_local.sh
else
  echo "tests/run.sh: Slurm template check not run here (needs root and slurm-wlm + munge installed)"
fi
