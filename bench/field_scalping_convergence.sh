#!/usr/bin/env bash
# The field pile against its scalping size (docs/field.md, "Does the segregation converge with the scalping
# size?"): the preset's periodic slice, 10 dumps (450 t), pardem's calibrated 1 m values, resting particles off,
# one E* for every size, the 5.8e9 Pa that the finest size's worst pair needs (200 mm on 1 m: 5.71e9 Pa for an
# impact overlap of 5 % of r, docs/field.md "Stiffness"), so that the scalping is the only thing that changes:
#   s600 s400 s300   psd.min_size_mm = 600, 400, 300: seeds 2021 and 2022, seed by seed
#   s200             psd.min_size_mm = 200: seed 2021, after the others (about 10 times a 400 mm run's cost)
#   s400_remove      field.scalping = "remove" at 400 mm (the curve cut, not renormalised): seed 2021
# Each setting and seed is an ordinary `pardem run` (bench/resting_validate.py): a finished run folder is not run
# again and a stopped one resumes from its checkpoint, so the same command goes on where it stopped. The table
# is `bench/field_convergence.py` over the finished folders, written to TABLE (default RUNS/convergence.json;
# docs/field/convergence_10dumps.json for the docs' table).
#
#   bash bench/field_scalping_convergence.sh RUNS_DIR [TABLE] [extra resting_validate.py options, e.g. --ranks 2]
set -euo pipefail
TABLE_NAME=convergence.json
source "$(dirname "$0")/queue_args.sh"
COMMON=(--dmax 1.0 --parameters "$ROOT/docs/calibration/calibration.json:1000" --set field.dumps=10
        --set contact.effective_modulus=5.8e9 --set resting.enabled=false --set 'field.sides="periodic"')
validate() { PYTHONPATH="$ROOT" "$PY" "$ROOT/bench/resting_validate.py" "$ROOT/scenarios/field_dump.toml" "$RUNS" \
    "${COMMON[@]}" "$@" > /dev/null; }
validate --seeds 2021 2022 --setting s600 psd.min_size_mm=600 --setting s400 psd.min_size_mm=400 \
    --setting s300 psd.min_size_mm=300 --out "$RUNS/summary_600_300.json" "$@"
validate --seeds 2021 --setting s400 psd.min_size_mm=400 --setting s400_remove psd.min_size_mm=400 \
    'field.scalping="remove"' --setting s200 psd.min_size_mm=200 --out "$RUNS/summary_400_200.json" "$@"
PYTHONPATH="$ROOT" "$PY" "$ROOT/bench/field_convergence.py" "$RUNS"/s600_* "$RUNS"/s400_2* "$RUNS"/s400_remove_* \
    "$RUNS"/s300_* "$RUNS"/s200_* --out "$TABLE" --markdown
