#!/usr/bin/env bash
# Strong and weak scaling of `pardem bench` on the shared 100k bed, with LIGGGHTS 3.8 on 2 ranks, run in turn.
#
# Usage: bash bench/scaling.sh [STEPS=300] [REPEATS=3]
#
# One round runs, one right after the other:
#   A  pardem, 1 rank,  100k bed          (strong scaling: A against B)
#   B  pardem, 2 ranks, 100k bed          (weak scaling: B against H)
#   L  LIGGGHTS, 2 ranks, 100k bed        (bash /work/shared/bench/liggghts/run.sh 100k STEPS 2)
#   H  pardem, 1 rank,  half the bed (x <= W/2, ~50k spheres, with a wall at W/2)
#   C  two independent 1-rank runs of that half bed at the same time (no MPI): what sharing the machine's
#      memory and cores costs by itself; B against C leaves out that cost, which no decomposition avoids
# REPEATS rounds (A B L H A B L H ...) so that drift of the shared host hits every case alike. Every JSON line
# goes to bench/results/scaling-DATE.jsonl; the summary gives medians, the strong-scaling efficiency
# T(1) / (2 T(2)) and the weak-scaling ratio T(2 ranks, 100k) / T(1 rank, 50k) per step, from the medians of
# each case and, as a second estimate, as the median of the ratios within each round.
# Environment: PARDEM_PYTHON (default .venv/bin/python), its venv's mpiexec (MPICH); LIGGGHTS uses OpenMPI's
# /usr/bin/mpirun through its own script. Skip LIGGGHTS with NO_LIGGGHTS=1.
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-300}; repeats=${2:-3}
py=${PARDEM_PYTHON:-.venv/bin/python}
mpiexec=$(dirname "$py")/mpiexec
bench=${PARDEM_BENCH_DIR:-$(cd .. && pwd)/shared/bench}
export PYTHONPATH=$(pwd)${PYTHONPATH:+:$PYTHONPATH} OMP_NUM_THREADS=1
mkdir -p bench/results
out=bench/results/scaling-$(date -u +%Y%m%dT%H%M%S).jsonl
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
n_half=$("$py" bench/half_bed.py "$bench/bed_100k.csv.gz" "$tmp/half.csv.gz" 0.667)
half=(--set "particles.0.file=\"$tmp/half.csv.gz\"" --set "walls.2.point=[0.3335, 0.0, 0.0]")
echo "# $(date -u) steps=$steps repeats=$repeats half-bed spheres=$n_half load: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
tag() { "$py" -c "import json,sys; d=json.loads(sys.stdin.readline()); d['case']='$1'; print(json.dumps(d))"; }
for r in $(seq "$repeats"); do
  "$py" -m pardem bench "$bench/bed_100k.toml" --steps "$steps" | tag A | tee -a "$out"
  "$mpiexec" -n 2 "$py" -m pardem bench "$bench/bed_100k.toml" --steps "$steps" | grep '^{' | tag B | tee -a "$out"
  if [ "${NO_LIGGGHTS:-0}" != 1 ]; then
    bash "$bench/liggghts/run.sh" 100k "$steps" 2 | tag L | tee -a "$out"
  fi
  "$py" -m pardem bench "$bench/bed_100k.toml" --steps "$steps" "${half[@]}" | tag H | tee -a "$out"
  "$py" -m pardem bench "$bench/bed_100k.toml" --steps "$steps" "${half[@]}" > "$tmp/c1" &
  "$py" -m pardem bench "$bench/bed_100k.toml" --steps "$steps" "${half[@]}" > "$tmp/c2"
  wait
  # the slower of the two, as the slowest rank of B
  "$py" -c "import json,sys; a=[json.load(open(f)) for f in sys.argv[1:]]; d=max(a, key=lambda r: r['seconds']); d['cpu_seconds']=max(r['cpu_seconds'] for r in a); print(json.dumps(d))" "$tmp/c1" "$tmp/c2" | tag C | tee -a "$out"
done
"$py" - "$out" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
med = {}
for case in "ABLHC":
    s = [r["seconds"] / r["steps"] for r in rows if r["case"] == case]
    if s:
        med[case] = statistics.median(s)
        n = [r["particles"] for r in rows if r["case"] == case][0]
        print(f"{case}: median {1e3 * med[case]:.2f} ms/step over {len(s)} runs "
              f"({n * 1e-6 / med[case]:.2f} M particle-steps/s)")
if "A" in med and "B" in med:
    print(f"strong scaling 1 -> 2 ranks (100k): efficiency T1/(2 T2) = {med['A'] / (2 * med['B']):.3f}")
if "B" in med and "L" in med:
    print(f"pardem 2 ranks / LIGGGHTS 2 ranks speed: {med['L'] / med['B']:.3f}")
cpu = {c: statistics.median([r["cpu_seconds"] / r["steps"] for r in rows if r["case"] == c])
       for c in "ABHC" if any(r["case"] == c and "cpu_seconds" in r for r in rows)}
if "A" in cpu and "B" in cpu:
    print(f"by CPU time of the slowest rank (less sensitive to a busy host): strong efficiency "
          f"{cpu['A'] / (2 * cpu['B']):.3f}" + (f", weak ratio {cpu['B'] / cpu['H']:.3f}" if "H" in cpu else ""))
if "B" in med and "H" in med:
    print(f"weak scaling: T(2 ranks, 100k) / T(1 rank, 50k) = {med['B'] / med['H']:.3f} per step")
if "C" in med and "H" in med:
    print(f"machine sharing alone: two 1-rank 50k runs at once / one alone = {med['C'] / med['H']:.3f} per step")
if "B" in med and "C" in med:
    print(f"decomposition alone: T(2 ranks, 100k) / T(two 1-rank 50k runs at once) = {med['B'] / med['C']:.3f} "
          f"per step; strong efficiency against that baseline T_C/T_B = {med['C'] / med['B']:.3f}")
# the same ratios within each round (cases run one right after the other), then their median: a host whose
# load drifts over minutes moves both sides of a round's ratio alike
rounds = {}
for r in rows:
    rounds.setdefault(r["case"], []).append(r["seconds"] / r["steps"])
k = min(len(v) for v in rounds.values())
def per_round(f):
    return [f(*(rounds[c][i] for c in "ABHC" if c in rounds)) for i in range(k)]
if all(c in rounds for c in "ABHC"):
    eff = per_round(lambda a, b, h, c: a / (2 * b))
    weak = per_round(lambda a, b, h, c: b / h)
    ctrl = per_round(lambda a, b, h, c: c / h)
    print("per round: strong efficiency " + " ".join(f"{x:.3f}" for x in eff) + f" (median {statistics.median(eff):.3f}); "
          "weak ratio " + " ".join(f"{x:.3f}" for x in weak) + f" (median {statistics.median(weak):.3f}); "
          "control " + " ".join(f"{x:.3f}" for x in ctrl) + f" (median {statistics.median(ctrl):.3f})")
b = [r for r in rows if r["case"] == "B"]
if b:
    print(f"2 ranks: ghosts {b[0]['ghosts']}, ghost refresh {b[0]['refresh_bytes_per_step'] / 1e3:.1f} kB/step "
          f"(both ranks), imbalance {b[0]['imbalance']:.3f}")
PY
echo "results: $out" >&2
