"""The reduced field end-dump (tests/test_scenario_field.py, two of its dumps) on 2 ranks against the same run
on one (run with mpiexec -n 2).

Slabs along x over [-1, 3.99] m (the platform's back to the end wall), split evenly at 1.5 m: the dumps
are released over rank 0's slab, the rock runs down the face across the boundary and the pile spreads over
both. The fixed face layer straddles the boundary too. The serial run is on rank 0 with pardem's
SerialDomain while rank 1 waits at the next collective call. Forces are summed in gid-pair order on any rank
count and the schedule's decisions (rest, next dump, next part) use global reductions, so the two runs take
the same steps: positions to 1e-9 m, the same particles, tags, dump log and contact count.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the reduced scenario

from decomposition import make_domain  # noqa: E402
from pardem.domain import SerialDomain  # noqa: E402
from scenarios import Scenario  # noqa: E402
from scenarios.field_dump import FIXED_GROUP  # noqa: E402
from helpers import final_arrays, reduced_field_folder  # noqa: E402
from test_scenario_field import SMALL  # noqa: E402

#: two dumps of the reduced run (its E* 2e8 Pa keeps the worst pair, 150 mm on 300 mm after a 2.3 m fall, under
#: the impact-overlap limit: scenarios.field_geometry.pair_overlap)
SMALL_2 = SMALL + ["field.dumps=2", "decomposition.rebalance_interval=100"]
SMALL_2_OFF = SMALL_2 + ["resting.enabled=false"]  # the engine without resting particles, whatever the preset says


@pytest.fixture(scope="module")
def dom():
    d = make_domain()
    assert d.size == 2, f"run under mpiexec -n 2: make_domain() gave a {d.size}-rank domain"
    return d


def test_field_dump_on_two_ranks_matches_one(dom):
    folder, toml = reduced_field_folder(dom, "pardem-field-ranks-")
    par = Scenario.from_toml(toml, SMALL_2_OFF, make_domain())
    res_par = par.execute(folder / "two", progress=False)
    contacts_par = par.sim.contact_count()
    d = par.sim.domain
    held = d.gather_array(np.array([par.sim.state.n_local]))
    migrated = d.sum(d.migrated)
    assert all(c["passed"] for c in res_par["checks"]), res_par["checks"]
    if dom.is_root:
        ser = Scenario.from_toml(toml, SMALL_2_OFF, SerialDomain())
        res_ser = ser.execute(folder / "one", progress=False)
        a, b = final_arrays(folder / "one"), final_arrays(folder / "two")
        for k in ("id", "dump", "group", "radius"):
            assert np.array_equal(a[k], b[k]), k
        err = np.abs(a["position"] - b["position"]).max()
        assert err <= 1e-9, f"positions differ by {err:.3g} m"
        fixed = a["group"] == FIXED_GROUP
        assert np.array_equal(a["position"][fixed], b["position"][fixed])  # the face layer did not move
        assert ser.sim.contact_count() == contacts_par
        assert res_ser["steps"] == res_par["steps"]
        assert res_ser["dumps"] == res_par["dumps"]
        for k in ("slope_angle_deg", "crest_x_m", "toe_x_m", "simulated_time_s"):
            assert res_ser[k] == pytest.approx(res_par[k], rel=1e-9, abs=1e-12, nan_ok=True), k
        assert json.loads((folder / "two" / "results.json").read_text())["particles"] == a["id"].size
        # one session each, on its own rank count, over the whole run
        for res, ranks in ((res_ser, 1), (res_par, 2)):
            (s,) = res["sessions"]
            assert s["ranks"] == ranks and s["from_step"] == 0 and s["to_step"] == res["steps"], s
        assert held.min() > 0, f"particles per rank {held.tolist()}"
        assert migrated > 0
    dom.barrier()


@pytest.mark.parametrize("criterion,extra", [("speed", []), ("window", []),
                                             ("window", ["resting.min_depth=0.3"])])
def test_field_dump_with_resting_particles_on_two_ranks_matches_one(dom, criterion, extra):
    """The same with [resting] on: flags decided on the state every rank sees alike and carried by the ghost
    refresh, so that both runs put the same particles to rest at the same steps (with the criterion "window",
    the windows' anchors travel with migrating particles; with a min_depth, every rank holds the same surface
    map, one Dmax of 300 mm deep)."""
    folder, toml = reduced_field_folder(dom, "pardem-field-rest-")
    sets = SMALL_2 + ["resting.enabled=true", "resting.interval=20", f"resting.criterion={criterion}"] + extra
    par = Scenario.from_toml(toml, sets, make_domain())
    res_par = par.execute(folder / "two", progress=False)
    resting_par = par.sim.resting_count()
    flags_par = par.sim.domain.gather(par.sim.state)
    if dom.is_root:
        ser = Scenario.from_toml(toml, sets, SerialDomain())
        res_ser = ser.execute(folder / "one", progress=False)
        a, b = final_arrays(folder / "one"), final_arrays(folder / "two")
        assert np.array_equal(a["id"], b["id"])
        # bit for bit: a decision against a threshold would turn any round-off difference into another run
        err = np.abs(a["position"] - b["position"]).max()
        assert err == 0.0, f"positions differ by {err:.3g} m"
        assert ser.sim.resting_count() == resting_par
        assert np.array_equal(ser.sim.gathered().rest, flags_par.rest)
        fixed = ser.sim.gathered().group == FIXED_GROUP
        assert resting_par > fixed.sum(), "some dumped rock should be at rest at the end"
        assert res_ser["steps"] == res_par["steps"] and res_ser["dumps"] == res_par["dumps"]
        assert [d["resting_fraction_end"] for d in res_ser["dumps"]] == [d["resting_fraction_end"]
                                                                         for d in res_par["dumps"]]
    dom.barrier()
