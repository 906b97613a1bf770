#!/usr/bin/env bash
# Run a command once the shared host gives two full cores: a probe times one 200-step run of the 20k bed alone,
# then two at once; when two at once take less than RATIO (default 1.05) times as long as one alone, and the run
# alone is not slower than ALONE seconds (default 1.40), the command starts. Until then the probe repeats every
# 90 s. Each probe is one line in bench/results/quiet_probe.log.
#
# Usage: bash bench/when_quiet.sh [COMMAND ...]     (default: bash bench/scaling.sh 300 5)
# Environment: PARDEM_PYTHON (default .venv/bin/python), RATIO, ALONE, PARDEM_BENCH_DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
py=${PARDEM_PYTHON:-.venv/bin/python}
bench=${PARDEM_BENCH_DIR:-$(cd .. && pwd)/shared/bench}
ratio_max=${RATIO:-1.05}; alone_max=${ALONE:-1.40}
[ $# -gt 0 ] || set -- bash bench/scaling.sh 300 5
mkdir -p bench/results
log=bench/results/quiet_probe.log
probe() { "$py" -m pardem bench "$bench/bed_20k.toml" --steps 200 \
            | "$py" -c "import json,sys; print(json.loads(sys.stdin.readline())['seconds'])"; }
while true; do
  alone=$(probe)
  probe > "$log.tmp" & pair=$(probe); wait; other=$(cat "$log.tmp"); rm -f "$log.tmp"
  ratio=$("$py" -c "print(round(max($pair, $other) / $alone, 3))")
  echo "$(date -u +%H:%M:%S) alone $alone s, two at once $pair $other s, ratio $ratio" | tee -a "$log"
  if "$py" -c "import sys; sys.exit(0 if $ratio < $ratio_max and $alone < $alone_max else 1)"; then
    echo "$(date -u +%H:%M:%S) quiet: $*" | tee -a "$log"
    exec "$@"
  fi
  sleep 90
done
