"""The section rules of the segregation test as levers: finished runs measured again with other rules, against
the same runs as they measured themselves, seed by seed (no new run).

    .venv/bin/python bench/section_levers.py RUNS_DIR --reference preset --seeds 1 2 3 \\
        --rule bands surface_rule=bands --rule fitted height_rule=fitted --rule depth0.2 surface_depth_m=0.2 \\
        [--out sections.json]

RUNS_DIR/REFERENCE_SEED are finished segregation runs (``bench/resting_validate.py`` names them so). Each is
measured by ``pardem post``'s measure (:class:`scenarios.segregation_post.SegregationPost`) with the rules its
results.json keeps in ``measure``, which must give back its results.json sections (checked), and again with
each ``--rule``'s changes of those keys (``surface_rule`` ridge/bands, ``surface_bands``, ``height_rule``
top/fitted, ``surface_depth_m``). The summary has the format of ``bench/resting_validate.py --keys
segregation`` (the first "setting" the runs as they are), so ``bench/levers.py add`` takes its rows; each
setting also gives every section's mass (kg), mean over the seeds, since a rule that leaves a section too small
to sieve is not the lab's.
"""
from __future__ import annotations

import argparse
import copy
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from resting_validate import emit, stats, summarise_keys  # noqa: E402

RULE_KEYS = {"surface_rule": str, "surface_bands": int, "height_rule": str, "surface_depth_m": float}


def _clean(v):
    """NaN (an empty section's D value) as None, as results.json writes it."""
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    return None if isinstance(v, float) and not math.isfinite(v) else v


def measured(run: Path, changes_list) -> tuple[dict, list]:
    """The run's results.json, and its final state (read once) measured with results.json's rules changed by
    each ``changes`` of ``changes_list`` in turn."""
    from postproc.post import particles_at, read_run
    from scenarios.segregation_post import SegregationPost
    results, cfg, _ = read_run(run)
    p = particles_at(run, None)
    out = []
    for changes in changes_list:
        changed = copy.deepcopy(results)
        changed["measure"].update(changes)
        c = cfg
        if "surface_depth_m" in changes:
            c = copy.deepcopy(cfg)
            c["segregation"]["surface_depth"] = changes["surface_depth_m"]
        res, _ = SegregationPost().sections(p, c, changed)
        out.append({"wall_seconds": 0.0, "sections": _clean(res["sections"]),
                    "segregation_index_percent": _clean(res["segregation_index_percent"])})
    return results, out


def markdown(summary: dict) -> str:
    """Each rule's S1 and S3 D50, D50 increase (mean ± standard error over the seeds) and the masses of S1-S3
    (kg, means), as docs/calibration.md quotes them (tests/test_results_quoted.py)."""
    rows = ["| rule | S1 D50 (mm) | S3 D50 (mm) | D50 increase S1 to S3 (%) | S1 / S2 / S3 mass (kg) |",
            "|---|---|---|---|---|"]
    for name, e in summary["settings"].items():
        v = [f"{e[k]['mean']:.1f} ± {e[k]['se']:.1f}" for k in ("S1_D50_mm", "S3_D50_mm", "d50_increase_percent")]
        mass = " / ".join(f"{e['section_mass_kg'][sec]['mean']:.1f}" for sec in ("S1", "S2", "S3"))
        rows.append(f"| {name} | {' | '.join(v)} | {mass} |")
    return "\n".join(rows)


def parse_rule(words) -> tuple[str, dict]:
    name, changes = words[0], {}
    for w in words[1:]:
        k, _, v = w.partition("=")
        if k not in RULE_KEYS or not v:
            raise SystemExit(f"pardem: --rule {name}: {w!r}: give KEY=VALUE with KEY one of {', '.join(RULE_KEYS)}")
        changes[k] = RULE_KEYS[k](v)
    return name, changes


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs_dir")
    p.add_argument("--reference", default="preset")
    p.add_argument("--seeds", type=int, nargs="+", required=True)
    p.add_argument("--rule", nargs="+", action="append", required=True, metavar="NAME KEY=VALUE")
    p.add_argument("--out")
    a = p.parse_args(argv)
    rules = [parse_rule(r) for r in a.rule]
    results = {a.reference: {}, **{n: {} for n, _ in rules}}
    masses = {n: {} for n in results}
    for seed in a.seeds:
        run = Path(a.runs_dir) / f"{a.reference}_{seed}"
        if not (run / "results.json").is_file():
            print(f"pardem: {run}: no results.json (a finished segregation run is needed)", file=sys.stderr)
            return 2
        own, (again, *others) = measured(run, [{}] + [changes for _, changes in rules])
        if any({f: again["sections"][k].get(f) for f in v} != _clean(v) for k, v in own["sections"].items()):
            print(f"pardem: {run}: measured again with its own rules, the sections differ from results.json",
                  file=sys.stderr)
            return 3
        results[a.reference][seed] = again
        for (name, _), m in zip(rules, others):
            results[name][seed] = m
    summary = summarise_keys(results, list(results), a.seeds, ["segregation"])
    for name in results:
        for sec in results[name][a.seeds[0]]["sections"]:
            masses[name][sec] = stats([results[name][s]["sections"][sec]["mass_kg"] for s in a.seeds])
        summary["settings"][name]["section_mass_kg"] = masses[name]
        summary["settings"][name]["rule"] = dict(rules).get(name, {})
    summary["command"] = " ".join(["bench/section_levers.py"] + (argv if argv is not None else sys.argv[1:]))
    return emit(summary, a.out)


if __name__ == "__main__":
    sys.exit(main())
