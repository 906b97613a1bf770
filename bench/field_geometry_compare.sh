#!/usr/bin/env bash
# The field scenario's geometry options against today's set-up (docs/field.md, "Geometry options"): the
# 400 mm pile of 10 dumps (E* = 3.15e9 Pa, as the resting comparison of docs/resting.md), 2 seeds, with
#   ref       frictionless side walls, the truck a block released at 2 m/s, the old face at 37 deg, ground z = 0
#             (the preset's set-up before its slice became periodic)
#   periodic  field.sides = "periodic"
#   walls20, periodic20  the same two side set-ups on a slice twice as wide (20 Dmax): the same 45 t dumps
#             over twice the width, so a pile half as thick; compared with each other
#   body      field.truck = "body" (tips to 50 deg in 15 s), its tail at the crest (field.bed_x = 0)
#   body_overhang  the same body with its tail one Dmax past the crest (field.bed_x = 1.0)
#   face29.5  field.face_angle = 29.5 (the material's own angle, docs/field.md)
#   terrain   field.terrain = scenarios/terrain/synthetic_terrain.stl
# Each setting and seed is an ordinary `pardem run` (bench/resting_validate.py); a finished run folder is not
# run again and a stopped one resumes from its checkpoint, so the same command goes on where it stopped. Two
# summaries: every option against `ref` (RUNS/summary_geometry.json) and periodic20 against walls20
# (RUNS/summary_geometry_width20.json); per setting the change of slope (deg), toe (m) and D50 by section (%)
# against the reference, mean and standard error over the seeds, printed as tables (bench/geometry_table.py).
#
#   bash bench/field_geometry_compare.sh RUNS_DIR [extra resting_validate.py options, e.g. --ranks 2]
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
RUNS="${1:?usage: bash bench/field_geometry_compare.sh RUNS_DIR [options]}"
shift
PY="${PYTHON:-$ROOT/.venv/bin/python}"
[ -x "$PY" ] || PY="$(command -v python3)"
mkdir -p "$RUNS"
# (the side walls set for every setting: the reference is the slice between them, the preset's before 2026-12-24;
# the periodic settings set their own sides after it)
COMMON=(--seeds 1 2 --dmax 1.0 --set psd.min_size_mm=400 --set field.dumps=10 --set contact.effective_modulus=3.15e9
        --set 'field.sides="walls"')
REF=(--setting ref resting.enabled=false)
PERIODIC=(--setting periodic resting.enabled=false 'field.sides="periodic"')
WALLS20=(--setting walls20 resting.enabled=false field.width=20.0)
PERIODIC20=(--setting periodic20 resting.enabled=false 'field.sides="periodic"' field.width=20.0)
BODY=(--setting body resting.enabled=false 'field.truck="body"' field.tip_time=15.0 field.tip_angle=50.0)
BODY_OVERHANG=(--setting body_overhang resting.enabled=false 'field.truck="body"' field.tip_time=15.0
    field.tip_angle=50.0 field.bed_x=1.0)
FACE=(--setting face29.5 resting.enabled=false field.face_angle=29.5)
TERRAIN=(--setting terrain resting.enabled=false 'field.terrain="terrain/synthetic_terrain.stl"')
validate() { PYTHONPATH="$ROOT" "$PY" "$ROOT/bench/resting_validate.py" "$ROOT/scenarios/field_dump.toml" "$RUNS" \
    "${COMMON[@]}" "$@"; }
# every run, seed by seed (the order of the runs made so far)
validate "${REF[@]}" "${PERIODIC[@]}" "${WALLS20[@]}" "${PERIODIC20[@]}" "${BODY[@]}" "${FACE[@]}" "${TERRAIN[@]}" \
    "${BODY_OVERHANG[@]}" --out "$RUNS/summary_all.json" "$@" > /dev/null
# the two summaries, from the finished runs
validate "${REF[@]}" "${PERIODIC[@]}" "${BODY[@]}" "${BODY_OVERHANG[@]}" "${FACE[@]}" "${TERRAIN[@]}" \
    --out "$RUNS/summary_geometry.json" "$@" > /dev/null
validate "${WALLS20[@]}" "${PERIODIC20[@]}" --out "$RUNS/summary_geometry_width20.json" "$@" > /dev/null
PYTHONPATH="$ROOT" "$PY" "$ROOT/bench/geometry_table.py" "$RUNS/summary_geometry.json"
PYTHONPATH="$ROOT" "$PY" "$ROOT/bench/geometry_table.py" "$RUNS/summary_geometry_width20.json"
