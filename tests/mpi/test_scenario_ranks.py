"""The lab-test scenarios on 2 ranks against the same scenario on one (run with mpiexec -n 2).

Reduced segregation (two dumps of 1 kg into an empty run, a flume split into two slabs that the growing pile
crosses, with rebalancing; the buckets emptied at once, and in three layers) and reduced repose (a fill, the lift, the run-out). The serial run is on rank 0
with pardem's SerialDomain while rank 1 waits at the next collective call. Forces are summed in gid-pair
order on any rank count and the schedule's decisions (rest, next dump) use global reductions, so the two
runs take the same steps; the bounds here allow round-off: positions to 1e-9 m, the same particles, dumps,
stages and contact count. That the reduced segregation run is the same to the last bit on 1 and 2 ranks is
tests/mpi/test_ranks_bitwise.py.
"""
from __future__ import annotations

import json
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
from test_scenario_resume import REPOSE  # noqa: E402
from test_scenario_segregation import SMALL as SEGREGATION  # noqa: E402

PRESETS = Path(__file__).resolve().parents[2] / "scenarios"
#: the reduced flume ends at 0.5 m: the domain [0, 0.5] m, first split evenly at 0.25 m
SEG_2 = [s for s in SEGREGATION if not s.startswith("walls.4")] + [
    "walls.4.point=[0.5, 0.0, 0.0]", "decomposition.hi=0.5", "decomposition.rebalance_interval=100"]


@pytest.fixture(scope="module")
def dom():
    d = make_domain()
    assert d.size == 2, f"run under mpiexec -n 2: make_domain() gave a {d.size}-rank domain"
    return d


def _run(toml, sets, folder, domain):
    sc = Scenario.from_toml(toml, sets, domain)
    res = sc.execute(folder, progress=False)
    return sc, res


def _final(folder):
    with h5py.File(Path(folder) / "final.h5", "r") as f:
        return {k: f[k][()] for k in ("id", "position", "velocity", "radius", "dump")}


def _compare(dom, toml, sets, keys):
    folder = Path(dom.bcast(tempfile.mkdtemp(prefix="pardem-scenario-ranks-") if dom.is_root else None))
    par, res_par = _run(toml, sets, folder / "two", make_domain())
    contacts_par = par.sim.contact_count()
    if dom.is_root:
        ser, res_ser = _run(toml, sets, folder / "one", SerialDomain())
        a, b = _final(folder / "one"), _final(folder / "two")
        assert np.array_equal(a["id"], b["id"]) and np.array_equal(a["dump"], b["dump"])
        assert np.array_equal(a["radius"], b["radius"])
        err = np.abs(a["position"] - b["position"]).max()
        assert err <= 1e-9, f"positions differ by {err:.3g} m"
        assert ser.sim.contact_count() == contacts_par
        for k in keys:
            assert res_ser[k] == pytest.approx(res_par[k], rel=1e-9, abs=1e-12), k
        assert json.loads((folder / "two" / "results.json").read_text())["particles"] == a["id"].size
    dom.barrier()
    return res_par, par


def test_segregation_on_two_ranks_matches_one(dom):
    res, par = _compare(dom, PRESETS / "segregation.toml", SEG_2, ["steps", "slope_angle_deg", "simulated_time_s"])
    assert res["at_rest"] and len(res["dumps"]) == 2
    # the dumps fell on rank 0's slab and the pile spread over both: particles migrated, both ranks hold some
    d = par.sim.domain
    held = d.gather_array(np.array([par.sim.state.n_local]))
    migrated = d.sum(d.migrated)
    if dom.is_root:
        assert held.min() > 0, f"particles per rank {held.tolist()}"
        assert migrated > 0
    dom.barrier()


def test_poured_segregation_on_two_ranks_matches_one(dom):
    """Buckets emptied in three layers (segregation.release_batches): the waiting layers are the same on both
    ranks, and each is inserted by the root at the same step."""
    pour = ["segregation.release_batches=3", "segregation.release_time=0.3"]
    res, _ = _compare(dom, PRESETS / "segregation.toml", SEG_2 + pour, ["steps", "slope_angle_deg"])
    assert res["at_rest"] and [len(d["batch_times_s"]) for d in res["dumps"]] == [3, 3]


def test_tipped_segregation_on_two_ranks_matches_one(dom):
    """Buckets tipped down the slope (segregation.release_order = "tip"): the whole content goes in at the
    dump, the waiting parts held fixed, and each rank lets go of the parts' particles it holds, by gid, at the
    same step."""
    tip = ["segregation.release_batches=4", "segregation.release_time=0.2", 'segregation.release_order="tip"',
           "segregation.release_speed=0.4"]
    res, _ = _compare(dom, PRESETS / "segregation.toml", SEG_2 + tip, ["steps", "slope_angle_deg"])
    assert res["at_rest"] and [len(d["batch_times_s"]) for d in res["dumps"]] == [4, 4]


def test_repose_on_two_ranks_matches_one(dom):
    res, _ = _compare(dom, PRESETS / "repose_19mm.toml", REPOSE,
                   ["steps", "repose_angle_deg", "cone_height_m", "cone_diameter_m", "surface_fit_angle_deg"])
    assert res["at_rest"]


def test_drop_test_on_two_ranks_matches_one(dom):
    """One simulation per damping value, each with its own domain; the sphere sits on one rank, the other is
    empty."""
    sets = ["drop.drop_height=0.1", "drop.local_damping_values=[0.0, 0.4]", "simulation.duration=1.0"]
    folder = Path(dom.bcast(tempfile.mkdtemp(prefix="pardem-drop-ranks-") if dom.is_root else None))
    _, res = _run(PRESETS / "drop_test.toml", sets, folder / "two", make_domain())
    assert all(c["passed"] for c in res["checks"]), res["checks"]
    if dom.is_root:
        _, ser = _run(PRESETS / "drop_test.toml", sets, folder / "one", SerialDomain())
        for a, b in zip(ser["runs"], res["runs"]):
            assert a["steps"] == b["steps"]
            assert a["rebound_height_m"] == pytest.approx(b["rebound_height_m"], rel=0, abs=1e-12)
    dom.barrier()
