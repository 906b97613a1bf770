#!/usr/bin/env bash
# Strong and weak scaling of `pardem bench` on the shared 100k bed, with LIGGGHTS 3.8 on 2 ranks, run in turn.
#
# Usage: bash bench/scaling.sh [STEPS=300] [REPEATS=5]
#
# One round runs, one right after the other:
#   A  pardem, 1 rank,  100k bed           (strong scaling: A against B; weak scaling: A against W)
#   B  pardem, 2 ranks, 100k bed
#   L  LIGGGHTS, 2 ranks, 100k bed         (bash $PARDEM_BENCH_DIR/liggghts/run.sh 100k STEPS 2)
#   W  pardem, 2 ranks, the bed and its mirror image across its wall at x = W (200k spheres, 2W wide,
#      bench/beds.py mirror): each rank holds a whole bed's work
#   D  two independent 1-rank runs of the 100k bed at the same time (no MPI): what sharing the machine's two
#      cores, caches and memory costs by itself; W against D leaves out that cost, which no decomposition avoids
#   H  pardem, 1 rank, the bed cut in half (x + R <= W/2, 50,422 spheres, a wall at W/2): the half bed of
#      earlier weak-scaling sets, kept for comparison (its cut face lost its contacts: 4.1 ball-ball contacts
#      per sphere against 4.8, so it does less work per sphere than a rank of B)
# REPEATS rounds (A B L W D H A B ...) so that drift of the shared host hits every case alike. Every JSON line
# goes to bench/results/scaling-DATE.jsonl; the summary gives medians, the strong-scaling efficiency
# T(1) / (2 T(2)) and the weak-scaling ratio T(2 ranks, 200k) / T(1 rank, 100k) per step, from the medians of
# each case and, as a second estimate, as the median of the ratios within each round.
# Environment: PARDEM_BENCH_DIR, the folder of the benchmark beds (bed_100k.toml, bed_100k.csv.gz, liggghts/;
# default ../shared/bench beside the clone); PARDEM_PYTHON (default .venv/bin/python), its venv's mpiexec (MPICH); LIGGGHTS uses OpenMPI's
# /usr/bin/mpirun through its own script. Skip LIGGGHTS with NO_LIGGGHTS=1.
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-300}; repeats=${2:-5}
py=${PARDEM_PYTHON:-.venv/bin/python}
mpiexec=$(dirname "$py")/mpiexec
bench=${PARDEM_BENCH_DIR:-$(cd .. && pwd)/shared/bench}
export PYTHONPATH=$(pwd)${PYTHONPATH:+:$PYTHONPATH} OMP_NUM_THREADS=1
mkdir -p bench/results
out=bench/results/scaling-$(date -u +%Y%m%dT%H%M%S).jsonl
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
n_half=$("$py" bench/beds.py half "$bench/bed_100k.csv.gz" "$tmp/half.csv.gz" 0.667)
half=(--set "particles.0.file=\"$tmp/half.csv.gz\"" --set "walls.2.point=[0.3335, 0.0, 0.0]")
n_mirror=$("$py" bench/beds.py mirror "$bench/bed_100k.csv.gz" "$tmp/mirror.csv.gz" 0.667)
mirror=(--set "particles.0.file=\"$tmp/mirror.csv.gz\"" --set "walls.2.point=[1.334, 0.0, 0.0]")
echo "# $(date -u) steps=$steps repeats=$repeats half-bed spheres=$n_half mirrored-bed spheres=$n_mirror" \
  "load: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
tag() { "$py" -c "import json,sys; d=json.loads(sys.stdin.readline()); d['case']='$1'; print(json.dumps(d))"; }
for r in $(seq "$repeats"); do
  "$py" -m pardem bench "$bench/bed_100k.toml" --steps "$steps" | tag A | tee -a "$out"
  "$mpiexec" -n 2 "$py" -m pardem bench "$bench/bed_100k.toml" --steps "$steps" | grep '^{' | tag B | tee -a "$out"
  if [ "${NO_LIGGGHTS:-0}" != 1 ]; then
    bash "$bench/liggghts/run.sh" 100k "$steps" 2 | tag L | tee -a "$out"
  fi
  "$mpiexec" -n 2 "$py" -m pardem bench "$bench/bed_100k.toml" --steps "$steps" "${mirror[@]}" | grep '^{' | tag W \
    | tee -a "$out"
  "$py" -m pardem bench "$bench/bed_100k.toml" --steps "$steps" > "$tmp/d1" &
  "$py" -m pardem bench "$bench/bed_100k.toml" --steps "$steps" > "$tmp/d2"
  wait
  # the slower of the two, as the slowest rank of W
  "$py" -c "import json,sys; a=[json.load(open(f)) for f in sys.argv[1:]]; d=max(a, key=lambda r: r['seconds']); d['cpu_seconds']=max(r['cpu_seconds'] for r in a); print(json.dumps(d))" "$tmp/d1" "$tmp/d2" | tag D | tee -a "$out"
  "$py" -m pardem bench "$bench/bed_100k.toml" --steps "$steps" "${half[@]}" | tag H | tee -a "$out"
done
"$py" - "$out" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
per = {}
for r in rows:
    per.setdefault(r["case"], []).append(r["seconds"] / r["steps"])
med = {c: statistics.median(v) for c, v in per.items()}
for case in "ABLWDH":
    if case in med:
        n = [r["particles"] for r in rows if r["case"] == case][0]
        print(f"{case}: median {1e3 * med[case]:.2f} ms/step over {len(per[case])} runs "
              f"({n * 1e-6 / med[case]:.2f} M particle-steps/s)")
ratios = {  # name: (function of the per-step times, cases it needs)
    "strong efficiency T_A/(2 T_B)": (lambda t: t["A"] / (2 * t["B"]), "AB"),
    "weak ratio T_W/T_A (2 ranks x 100k against 1 rank x 100k)": (lambda t: t["W"] / t["A"], "AW"),
    "control T_D/T_A (two 1-rank runs at once against one alone)": (lambda t: t["D"] / t["A"], "AD"),
    "decomposition alone T_W/T_D": (lambda t: t["W"] / t["D"], "WD"),
    "weak ratio with the cut half bed T_B/T_H": (lambda t: t["B"] / t["H"], "BH"),
    "pardem 2 ranks against LIGGGHTS 2 ranks T_L/T_B": (lambda t: t["L"] / t["B"], "BL"),
}
k = min(len(v) for v in per.values())
cpu = {c: statistics.median([r["cpu_seconds"] / r["steps"] for r in rows if r["case"] == c])
       for c in "ABWDH" if any(r["case"] == c and "cpu_seconds" in r for r in rows)}
for name, (f, need) in ratios.items():
    if not all(c in med for c in need):
        continue
    rounds = [f({c: per[c][i] for c in need}) for i in range(k)]
    line = (f"{name}: {f(med):.3f} from the medians; per round " + " ".join(f"{x:.3f}" for x in rounds)
            + f" (median {statistics.median(rounds):.3f})")
    if all(c in cpu for c in need):
        line += f"; by the CPU time of the slowest rank {f(cpu):.3f}"
    print(line)
for case in "BW":
    b = [r for r in rows if r["case"] == case]
    if b:
        print(f"{case}, 2 ranks: ghosts {b[0]['ghosts']}, ghost refresh {b[0]['refresh_bytes_per_step'] / 1e3:.1f} "
              f"kB/step (both ranks), imbalance {b[0]['imbalance']:.3f}")
PY
echo "results: $out" >&2
