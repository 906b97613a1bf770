"""Compare what two runs of the test suite wrote: every results.json, post*.nc and PNG figure under two pytest
base folders, file by file (the same relative paths).

A refactor that must not change any result is checked this way: run the serial suite on the old commit and
on the new one, each into its own base folder, then compare them:

    git worktree add --detach /tmp/old OLD_COMMIT
    (cd /tmp/old && PYTHONPATH=/tmp/old .venv/bin/python -m pytest -q tests --ignore=tests/mpi \\
        --ignore=tests/mpi_ranks -p no:cacheprovider --basetemp=/tmp/suite_old)
    .venv/bin/python -m pytest -q tests --ignore=tests/mpi --ignore=tests/mpi_ranks -p no:cacheprovider \\
        --basetemp=/tmp/suite_new
    .venv/bin/python tests/compare_outputs.py /tmp/suite_old /tmp/suite_new

results.json: every value equal after leaving out the timings (keys with ``_seconds``, ``wall_time``,
``timing``) and where a signal stopped a run (``resumed``, ``sessions``: the step a
SIGTERM lands on is a matter of timing); the base folders' own paths are masked. post*.nc: every variable
equal (NaN equal to NaN), every attribute but ``run_dir`` equal, the attributes in the same order. PNG: the
same bytes. Exit status 0 when everything compared is equal, 1 otherwise; a file missing on the new side
counts as a difference.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

#: results.json keys left out of the comparison (any key containing one of them)
SKIP = ("_seconds", "wall_time", "timing", "resumed", "sessions")


def _norm(x, root: Path):
    if isinstance(x, dict):
        return {k: _norm(v, root) for k, v in x.items() if not any(t in k for t in SKIP)}
    if isinstance(x, list):
        return [_norm(v, root) for v in x]
    if isinstance(x, str):
        return x.replace(str(root), "<base>")
    return x


def _diff(x, y, path="") -> list:
    if type(x) is not type(y):
        return [f"{path}: {type(x).__name__} against {type(y).__name__}"]
    if isinstance(x, dict):
        out = []
        for k in sorted(set(x) | set(y)):
            out += ([f"{path}.{k}: on one side only"] if k not in x or k not in y else _diff(x[k], y[k], f"{path}.{k}"))
        return out
    if isinstance(x, list):
        if len(x) != len(y):
            return [f"{path}: {len(x)} against {len(y)} items"]
        return [d for i, (u, v) in enumerate(zip(x, y)) for d in _diff(u, v, f"{path}[{i}]")]
    return [] if x == y else [f"{path}: {x!r} against {y!r}"]


def results_json(a: Path, b: Path, old: Path, new: Path) -> list:
    return _diff(_norm(json.loads(a.read_text()), old), _norm(json.loads(b.read_text()), new))


def netcdf(a: Path, b: Path, old: Path, new: Path) -> list:
    import numpy as np
    import xarray as xr
    with xr.open_dataset(a) as x, xr.open_dataset(b) as y:
        out = [f"variable {v}" for v in sorted(set(x.variables) | set(y.variables))
               if v not in x.variables or v not in y.variables
               or not np.array_equal(x[v].values, y[v].values, equal_nan=x[v].dtype.kind == "f")]
        out += [f"attribute {k}" for k in sorted(set(x.attrs) | set(y.attrs)) if k != "run_dir"
                and str(x.attrs.get(k)).replace(str(old), "") != str(y.attrs.get(k)).replace(str(new), "")]
        if list(x.attrs) != list(y.attrs):
            out.append("the attributes' order")
    return out


def png(a: Path, b: Path, old: Path, new: Path) -> list:
    return [] if a.read_bytes() == b.read_bytes() else ["bytes"]


KINDS = (("results.json", results_json), ("post*.nc", netcdf), ("*.png", png))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path, help="base folder of the reference suite run")
    ap.add_argument("new", type=Path, help="base folder of the suite run to check")
    a = ap.parse_args(argv)
    bad = 0
    for pattern, compare in KINDS:
        files = sorted(a.old.rglob(pattern))
        same = 0
        for f in files:
            g = a.new / f.relative_to(a.old)
            d = compare(f, g, a.old, a.new) if g.exists() else ["missing on the new side"]
            if d:
                print(f"{f.relative_to(a.old)}: {'; '.join(d[:5])}")
            else:
                same += 1
        bad += len(files) - same
        print(f"{pattern}: {len(files)} compared, {same} identical")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
