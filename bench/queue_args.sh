# The arguments of a resumable run queue (bench/segregation_levers.sh, bench/field_scalping_convergence.sh),
# sourced with the caller's own: RUNS_DIR [TABLE] [options]. Sets ROOT (the repository), RUNS (made if absent),
# TABLE (the second argument when it is not an option, else RUNS/$TABLE_NAME), PY ($PYTHON, the repository's
# .venv, else python3) and leaves the options in the caller's "$@".
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
RUNS="${1:?usage: bash bench/$(basename "$0") RUNS_DIR [TABLE] [options]}"
shift
TABLE="$RUNS/$TABLE_NAME"
if [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; then TABLE="$1"; shift; fi
PY="${PYTHON:-$ROOT/.venv/bin/python}"
[ -x "$PY" ] || PY="$(command -v python3)"
mkdir -p "$RUNS"
