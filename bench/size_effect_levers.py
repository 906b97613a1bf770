"""The repose test's size effect at fixed (mu, mu_r) under each lever: the angle of the larger specimen's cone
(38 mm) less that of the smaller one's (19 or 25 mm) at the same parameters, without and with a change of the
set-up.

    .venv/bin/python bench/size_effect_levers.py LOW_SUMMARY HIGH_SUMMARY --pair LOW=HIGH [--pair ...] \\
        [--names "19 mm" "38 mm"] [--keys repose_angle_deg surface_fit_angle_deg] \\
        --out docs/calibration/size_effect_levers.json
    .venv/bin/python bench/size_effect_levers.py --markdown docs/calibration/size_effect_levers.json

LOW_SUMMARY and HIGH_SUMMARY are ``bench/resting_validate.py`` summaries of the small and the large specimen run
at the same mu and mu_r, each with its own reference setting and the levers as settings against it; ``--pair``
names a lever's setting in each (``floor_rough=floor_rough``). For each key, with independent packings of the
two specimens:

    rise           = mean_high - mean_low,              se = sqrt(se_high^2 + se_low^2)
    change of rise = dmean_high - dmean_low,            se = sqrt(se(d_high)^2 + se(d_low)^2)

where the d are the seed-by-seed changes of each specimen under the lever (its summary's ``KEY_change``). A lever
turns the size effect's sign when its rise has the other sign than the reference's, beyond its standard error.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path


def rise(low: dict, high: dict) -> dict:
    """high - low of two summary entries (mean, se, n)."""
    return {"mean": high["mean"] - low["mean"], "se": math.hypot(high["se"], low["se"]),
            "n_low": low["n"], "n_high": high["n"]}


def size_effect(low: dict, high: dict, pairs: list, keys: list, names=("19 mm", "38 mm")) -> dict:
    """The table's data (module docstring) from the two summaries; ``names``: the small and the large specimen."""
    ref_low, ref_high = low["reference"], high["reference"]
    out = {"reference": {"low": ref_low, "high": ref_high}, "keys": keys, "names": list(names), "levers": {}}
    out["reference_rise"] = {k: rise(low["settings"][ref_low][k], high["settings"][ref_high][k]) for k in keys}
    for lo, hi in pairs:
        for name, summ in ((lo, low), (hi, high)):
            if name not in summ["settings"] or name == summ["reference"]:
                raise SystemExit(f"pardem: --pair: {name!r} is not a lever of its summary (settings: "
                                 f"{', '.join(summ['settings'])})")
        e = {"low": lo, "high": hi, "rise": {}, "rise_change": {}}
        for k in keys:
            e["rise"][k] = rise(low["settings"][lo][k], high["settings"][hi][k])
            e["rise_change"][k] = rise(low["settings"][lo][k + "_change"], high["settings"][hi][k + "_change"])
        out["levers"][lo] = e
    return out


def _cell(v: dict) -> str:
    return f"{v['mean']:+.2f} ± {v['se']:.2f}"


def markdown(res: dict) -> str:
    keys = res["keys"]
    low, high = res.get("names", ("19 mm", "38 mm"))
    head = ("| setting | " + " | ".join(f"{high} less {low}, {k} (deg)" for k in keys) + " | "
            + " | ".join(f"change of the rise, {k} (deg)" for k in keys) + " |")
    rows = [head, "|---" * (1 + 2 * len(keys)) + "|",
            f"| reference ({res['reference']['low']} / {res['reference']['high']}) | "
            + " | ".join(_cell(res["reference_rise"][k]) for k in keys) + " |" + " |" * len(keys)]
    for name, e in res["levers"].items():
        rows.append(f"| {name} | " + " | ".join(_cell(e["rise"][k]) for k in keys) + " | "
                    + " | ".join(_cell(e["rise_change"][k]) for k in keys) + " |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("low", nargs="?", type=Path)
    ap.add_argument("high", nargs="?", type=Path)
    ap.add_argument("--pair", action="append", default=[], metavar="LOW=HIGH")
    ap.add_argument("--keys", nargs="+", default=["repose_angle_deg", "surface_fit_angle_deg"])
    ap.add_argument("--names", nargs=2, default=["19 mm", "38 mm"], metavar=("LOW", "HIGH"),
                    help="the two specimens, as the table names them")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--markdown", type=Path, help="print the table of a written FILE, and nothing else")
    a = ap.parse_args(argv)
    if a.markdown:
        print(markdown(json.loads(a.markdown.read_text())))
        return 0
    if a.low is None or a.high is None:
        print("pardem: LOW_SUMMARY and HIGH_SUMMARY: both are needed", file=sys.stderr)
        return 2
    for p in (a.low, a.high):
        if not p.is_file():
            print(f"pardem: {p}: no such file", file=sys.stderr)
            return 2
    pairs = []
    for text in a.pair:
        if text.count("=") != 1:
            print(f"pardem: --pair: {text!r}: expected LOW=HIGH", file=sys.stderr)
            return 2
        pairs.append(tuple(text.split("=")))
    res = size_effect(json.loads(a.low.read_text()), json.loads(a.high.read_text()), pairs, a.keys, a.names)
    res["command"] = "bench/size_effect_levers.py " + " ".join(sys.argv[1:] if argv is None else argv)
    print(markdown(res))
    if a.out:
        a.out.write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
