"""One rank and two ranks give the same bits (run with mpiexec -n 2).

The reduced segregation run of tests/mpi/test_scenario_ranks.py (two dumps into a 0.5 m flume split into two
slabs, rebalanced, particles migrating both ways) is run on 2 ranks and on rank 0 alone with pardem's
SerialDomain (rank 1 waits at the next collective call). Every array of final.h5 (positions, velocities,
spins, wall and ball-ball contact history, tags), its time and step, every snapshot of snapshots.h5 and the
numbers of results.json must be equal to the last bit: no tolerance. A long run is chaotic, so a difference
of one ulp anywhere grows until the piles differ; only bit identity on the reduced run says that the full
preset on 2 ranks is the run on one.

What makes it so (docs/architecture.md, README "Parallel runs"): forces are summed per particle in the
(code, gid) order of its partners on any rank, a contact between a local and a ghost is computed by both
ranks from the same bits, the schedule's decisions use exact reductions (min, max, counts, and
``domain.fsum`` for the kinetic-energy rest criterion: a float sum over ranks would round differently).
"""
from __future__ import annotations

import json
import math
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the reduced scenarios

from decomposition import make_domain  # noqa: E402
from pardem.domain import SerialDomain  # noqa: E402
from scenarios import Scenario  # noqa: E402
from test_scenario_ranks import SEG_2  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.timeout(280)]

PRESET = Path(__file__).resolve().parents[2] / "scenarios" / "segregation.toml"
#: results.json entries that must be the same bits (wall times and the folder are not)
RESULTS = ("steps", "simulated_time_s", "final_energy_J_per_kg", "particles", "at_rest", "slope_angle_deg",
           "sections", "dumps")


@pytest.fixture(scope="module")
def dom():
    d = make_domain()
    assert d.size == 2, f"run under mpiexec -n 2: make_domain() gave a {d.size}-rank domain"
    return d


def _datasets(path) -> dict:
    """Every dataset of an HDF5 file by its path, and the root's attributes as ``@name``."""
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
        out.update({f"@{k}": v for k, v in f.attrs.items()})
    return out


def _unequal(a: dict, b: dict, skip=()) -> list:
    """Names whose values are not the same bits (NaN equal to NaN), with the largest difference."""
    bad = []
    for k in sorted(set(a) | set(b)):
        if any(k.startswith(s) for s in skip):
            continue
        if k not in a or k not in b:
            bad.append(f"{k}: only in {'one' if k in a else 'two'}")
            continue
        x, y = np.atleast_1d(a[k]), np.atleast_1d(b[k])
        if x.shape != y.shape:
            bad.append(f"{k}: shapes {x.shape} and {y.shape}")
        elif x.dtype.kind == "f" and not np.array_equal(np.ascontiguousarray(x).view(np.uint8),
                                                        np.ascontiguousarray(y).view(np.uint8)):
            bad.append(f"{k}: largest difference {np.nanmax(np.abs(x - y)):.3g}")
        elif x.dtype.kind != "f" and not np.array_equal(x, y):
            bad.append(f"{k}: differs")
    return bad


def _first_snapshot_apart(a: dict, b: dict):
    """The time of the first snapshot at which the positions differ, or None."""
    key, times = "particles/all/position/value", a.get("observables/columns/time", [])
    for t, (x, y) in enumerate(zip(a[key], b[key])):
        if x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):  # NaN: not yet inserted
            return float(times[t]) if t < len(times) else t
    return None


def _run(sets, folder, domain, preset=PRESET):
    sc = Scenario.from_toml(preset, sets, domain)
    return sc, sc.execute(folder, progress=False)


def _same_bits(folder, res_one, res_two, results=RESULTS):
    """final.h5, snapshots.h5 and the results.json entries of the runs in folder/one and folder/two."""
    one, two = _datasets(folder / "one" / "final.h5"), _datasets(folder / "two" / "final.h5")
    assert {"position", "velocity", "angular_velocity", "wall_history", "contacts/key",
            "contacts/history"} <= set(one)
    bad = _unequal(one, two)
    s1, s2 = _datasets(folder / "one" / "snapshots.h5"), _datasets(folder / "two" / "snapshots.h5")
    bad += [f"snapshots.h5 {b}" for b in _unequal(s1, s2, skip=("h5md",))]
    assert not bad, (f"1 and 2 ranks differ (positions first at t = {_first_snapshot_apart(s1, s2)} s): "
                     + "; ".join(bad))
    for k in results:
        assert json.dumps(res_one[k]) == json.dumps(res_two[k]), k


def test_reduced_segregation_is_bit_identical_on_one_and_two_ranks(dom):
    folder = Path(dom.bcast(tempfile.mkdtemp(prefix="pardem-bitwise-") if dom.is_root else None))
    par, res_two = _run(SEG_2, folder / "two", make_domain())
    d = par.sim.domain
    held = d.gather_array(np.array([par.sim.state.n_local]))
    migrated = d.sum(d.migrated)
    ghosts = d.stats()["ghosts"]
    if dom.is_root:
        _, res_one = _run(SEG_2, folder / "one", SerialDomain())
        # the 2-rank run was a parallel one: both ranks held particles, some migrated, the slabs were moved
        assert held.min() > 0 and migrated > 0 and ghosts > 0 and d.rebalances, (held, migrated, ghosts)
        _same_bits(folder, res_one, res_two)
    dom.barrier()


def test_reduced_field_dumps_are_bit_identical_on_one_and_two_ranks(dom):
    """Two dumps of the reduced field run with resting particles on (criterion "window"): the same bits on
    1 and 2 ranks, the dump's rest criterion and the resting flags deciding the same steps. (Its float sums
    over ranks happen to round alike on this small pile: the segregation test above is the one that catches a
    rest criterion summed per rank.)"""
    from helpers import reduced_field_folder
    from test_field_ranks import SMALL_2
    folder, toml = reduced_field_folder(dom, "pardem-bitwise-field-")
    sets = SMALL_2 + ["resting.enabled=true", "resting.criterion=window"]
    par, res_two = _run(sets, folder / "two", make_domain(), toml)
    held = par.sim.domain.gather_array(np.array([par.sim.state.n_local]))
    if dom.is_root:
        _, res_one = _run(sets, folder / "one", SerialDomain(), toml)
        assert held.min() > 0, held
        assert res_one["parameters"]["resting"]["enabled"]
        _same_bits(folder, res_one, res_two, ("steps", "simulated_time_s", "final_energy_J_per_kg",
                                              "final_max_speed_m_per_s", "particles", "dumps", "sections",
                                              "slope_angle_deg", "crest_x_m", "toe_x_m"))
    dom.barrier()


def test_fsum_is_the_same_bits_however_the_values_are_spread(dom):
    """``domain.fsum`` gives the correctly rounded sum of all ranks' values (math.fsum of all of them), where
    adding each rank's float sum would not: 1 + 1e-16 + 1e-16 is 1.0 added in turn on one rank, 1 + 2e-16 on
    two."""
    assert dom.sum(1.0 if dom.rank == 0 else 2e-16) != np.sum([1.0, 1e-16, 1e-16])  # why fsum is needed
    mine = np.array([1.0]) if dom.rank == 0 else np.array([1e-16, 1e-16])
    assert dom.fsum(mine) == math.fsum([1.0, 1e-16, 1e-16]) == SerialDomain().fsum([1.0, 1e-16, 1e-16])
    rng = np.random.default_rng(7)
    values = rng.standard_normal(5000) * 10.0 ** rng.integers(-20, 20, 5000)  # the same on both ranks
    whole = SerialDomain().fsum(values)
    assert whole == math.fsum(values)
    for cut in (0, 1, 2500, 4999, 5000):
        part = values[:cut] if dom.rank == 0 else values[cut:][::-1]
        assert dom.fsum(part) == whole, cut
    assert dom.fsum(np.zeros(0)) == 0.0
