"""The docs quote the committed results files, not numbers typed by hand.

Each results file (JSON, written by a bench script from finished runs) has a renderer, the same function the
script prints its Markdown table with; every line of the rendered table must appear, as it is, in the doc that
quotes it. A run repeated with other numbers, or a table edited by hand, fails here until the doc is updated
from the file. docs/presets.json (bench/preset_results.py) holds every preset's figures, each of its tables
quoted where the docs give them; the committed calibration report is its calibration.json drawn again.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import field_convergence  # noqa: E402
import allreduce_cost  # noqa: E402
import buried_fraction  # noqa: E402
import checkouts_compare  # noqa: E402
import memory_peak  # noqa: E402
import compare  # noqa: E402
import field_cost  # noqa: E402
import field_growth  # noqa: E402
import field_projection  # noqa: E402
import field_run_facts  # noqa: E402
import geometry_table  # noqa: E402
import slab_scaling  # noqa: E402
import levers  # noqa: E402
import pair_counts  # noqa: E402
import pair_levers  # noqa: E402
import pair_profile  # noqa: E402
import preset_results  # noqa: E402
import resting_validate  # noqa: E402
import s1_by_bucket  # noqa: E402
import section_levers  # noqa: E402
import size_effect_levers  # noqa: E402

from scenarios.calibration import plots, report, size_effect  # noqa: E402

#: (results file, the doc that quotes it, the renderer of its table)
QUOTED = [(path, ROOT / "docs" / "resting.md", resting_validate.markdown)
          for path in sorted((ROOT / "docs" / "resting").glob("*.json"))]
QUOTED += [(path, ROOT / "docs" / "field.md", field_convergence.markdown)
           for path in sorted((ROOT / "docs" / "field").glob("convergence*.json"))]
QUOTED += [(path, ROOT / "docs" / "resting.md", buried_fraction.markdown)
           for path in sorted((ROOT / "docs" / "field").glob("buried*.json"))]
#: the committed 2,700 t runs: each one's pile at the end, from its results.json
QUOTED += [(path, ROOT / "docs" / "field.md", field_convergence.pile_tables)
           for path in sorted(ROOT.glob("docs/field2700*/results.json"))]
QUOTED += [(path, ROOT / "docs" / "field.md", field_run_facts.facts)
           for path in sorted(ROOT.glob("docs/field2700*/results.json"))]
#: their measures as the pile grew (bench/field_growth.py), where the run folder was there to measure
QUOTED += [(path, ROOT / "docs" / "field.md", field_growth.markdown)
           for path in sorted(ROOT.glob("docs/field2700*/growth.json"))]
#: the field geometry options against the reference set-up (bench/field_geometry_compare.sh)
QUOTED += [(path, ROOT / "docs" / "field.md", geometry_table.markdown)
           for path in sorted((ROOT / "docs" / "field").glob("geometry*.json"))]
QUOTED += [(path, ROOT / "docs" / "field.md", field_cost.markdown)
           for path in sorted((ROOT / "docs" / "field").glob("dump_cost*.json"))]
QUOTED += [(path, ROOT / "docs" / "field.md", slab_scaling.markdown)
           for path in sorted((ROOT / "docs" / "field").glob("slab_scaling*.json"))]
QUOTED += [(path, ROOT / "docs" / "field.md", field_cost.curve_markdown)
           for path in sorted((ROOT / "docs" / "field").glob("dump_curve*.json"))]
#: the field pile's wall time projected to finer scalping and more cores (bench/field_projection.py)
QUOTED += [(path, ROOT / "docs" / "field.md", field_projection.markdown)
           for path in sorted((ROOT / "docs" / "field").glob("projection*.json"))]
QUOTED += [(path, ROOT / "docs" / "calibration.md", resting_validate.markdown)
           for path in sorted((ROOT / "docs" / "calibration").glob("cone*_levers.json"))]
QUOTED += [(path, ROOT / "docs" / "calibration.md", levers.markdown)
           for path in sorted((ROOT / "docs" / "calibration").glob("levers*.json"))]
#: the repose test's size effect at fixed (mu, mu_r) under the levers (bench/size_effect_levers.py)
QUOTED += [(path, ROOT / "docs" / "calibration.md", size_effect_levers.markdown)
           for path in sorted((ROOT / "docs" / "calibration").glob("size_effect_*.json"))]
QUOTED += [(ROOT / "docs" / "calibration" / "sections_levers.json", ROOT / "docs" / "calibration.md",
            section_levers.markdown)]
#: what the segregation test's surface sections are made of, bucket by bucket (bench/s1_by_bucket.py)
QUOTED += [(path, ROOT / "docs" / "calibration.md", s1_by_bucket.markdown)
           for path in sorted((ROOT / "docs" / "calibration").glob("s1_by_bucket*.json"))]
#: pardem against LIGGGHTS on the shared beds (bench/compare.py --record) and the pair loop's levers
QUOTED += [(ROOT / "bench" / "compare.json", ROOT / "bench" / "README.md", compare.markdown),
           (ROOT / "bench" / "pair_levers.json", ROOT / "bench" / "README.md", pair_levers.markdown),
           (ROOT / "bench" / "pair_parts.json", ROOT / "bench" / "README.md", pair_profile.parts_markdown),
           (ROOT / "bench" / "pair_counts.json", ROOT / "bench" / "README.md", pair_counts.markdown),
           (ROOT / "bench" / "pair_counts_orders.json", ROOT / "bench" / "README.md", pair_counts.markdown),
           (ROOT / "bench" / "checkouts.json", ROOT / "bench" / "README.md", checkouts_compare.markdown),
           (ROOT / "bench" / "checkouts_memory.json", ROOT / "bench" / "README.md", checkouts_compare.markdown),
           (ROOT / "bench" / "checkouts_unsigned.json", ROOT / "bench" / "README.md", checkouts_compare.markdown),
           (ROOT / "bench" / "memory_peak.json", ROOT / "bench" / "README.md", memory_peak.markdown),
           (ROOT / "bench" / "allreduce.json", ROOT / "bench" / "README.md", allreduce_cost.markdown)]
#: every preset's figures (bench/preset_results.py): each table in the doc that quotes it
PRESETS = ROOT / "docs" / "presets.json"
QUOTED += [(PRESETS, ROOT / doc, preset_results.TABLES[table])
           for doc, table in (("scenarios/README.md", "results"), ("scenarios/README.md", "segregation"),
                              ("docs/postproc.md", "rules"), ("docs/calibration.md", "hold"))]
#: the committed calibration report, drawn again from its calibration.json (python -m scenarios.calibration.report),
#: and the size-effect verdict that docs/calibration.md repeats
SWEEP = ROOT / "docs" / "calibration" / "calibration.json"
QUOTED += [(SWEEP, ROOT / "docs" / "calibration" / "calibration.md",
            lambda r: report.markdown(r, r["sweep"]["config"], plots.FIGURES)),
           (SWEEP, ROOT / "docs" / "calibration.md", lambda r: size_effect.verdict(r["size_effect"]))]


def test_there_are_results_files_to_check():
    assert QUOTED, "no committed results file found under docs/resting or docs/field"


@pytest.mark.parametrize("path, doc, render", QUOTED,
                         ids=[f"{p.name}-{d.name}-{getattr(r, '__name__', '')}" for p, d, r in QUOTED])
def test_the_doc_quotes_the_results_file(path, doc, render):
    table = render(json.loads(path.read_text()))
    text = doc.read_text()
    missing = [line for line in table.splitlines() if line not in text]
    assert not missing, f"{doc.name} does not quote {path.name}: regenerate the table; first missing line:\n" \
                        f"{missing[0]}"


def test_the_field_page_quotes_the_scalping_table_the_code_computes():
    """docs/field.md's table of spheres and timestep against the scalping size (bench/field_scalping_table.py,
    from the preset curve and the scenario's own rules, no run): a change of the curve or of the rules shows."""
    import field_scalping_table
    table = field_scalping_table.markdown(field_scalping_table.rows())
    text = (ROOT / "docs" / "field.md").read_text()
    missing = [line for line in table.splitlines() if line not in text]
    assert not missing, f"field.md does not quote bench/field_scalping_table.py; first missing line:\n{missing[0]}"
