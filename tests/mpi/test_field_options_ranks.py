"""The field scenario's periodic slice and tipping truck body (tests/test_field_geometry_options.py) on 2 ranks
against the same run on one, bit for bit (run with mpiexec -n 2).

Slabs along x (the platform's back to the end wall) split evenly: in the periodic slice the rock meets its
images through y = 0 = width on both ranks, with the resting scheme off and on (the same flags on both);
the body (a mesh wall over rank 0's slab) turns about its hinge at the crest, and each rank places the
triangles that reach its slab. The serial run is on rank 0 with pardem's SerialDomain while rank 1 waits at
the next collective call.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the reduced scenario

from decomposition import make_domain  # noqa: E402
from pardem.domain import SerialDomain  # noqa: E402
from scenarios import Scenario  # noqa: E402
from scenarios import field_dump as fd  # noqa: E402
from field_cases import SMALL  # noqa: E402
from helpers import final_arrays, reduced_field_folder  # noqa: E402

OPTIONS = {
    "periodic": ["field.sides=\"periodic\""],
    "periodic resting": ["field.sides=\"periodic\"", "resting.enabled=true", "resting.interval=20",
                         "resting.checks=2"],
    "body": ["field.truck=\"body\"", "field.release_batches=1", "field.tip_time=0.6"],
}


@pytest.fixture(scope="module")
def dom():
    d = make_domain()
    assert d.size == 2, f"run under mpiexec -n 2: make_domain() gave a {d.size}-rank domain"
    return d


@pytest.mark.parametrize("option", sorted(OPTIONS))
def test_field_option_on_two_ranks_matches_one_bit_for_bit(dom, option):
    sets = SMALL + ["resting.enabled=false"] + OPTIONS[option] + ["field.dumps=2",
                                                                  "decomposition.rebalance_interval=100"]
    folder, toml = reduced_field_folder(dom, f"pardem-field-{option}-")
    par = Scenario.from_toml(toml, sets, make_domain())
    res_par = par.execute(folder / "two", progress=False)
    held = par.sim.domain.gather_array(np.array([par.sim.state.n_local]))
    contacts_par = par.sim.contact_count()
    resting_par = par.sim.resting_count()
    assert all(c["passed"] for c in res_par["checks"]), res_par["checks"]
    if dom.is_root:
        ser = Scenario.from_toml(toml, sets, SerialDomain())
        res_ser = ser.execute(folder / "one", progress=False)
        a, b = final_arrays(folder / "one"), final_arrays(folder / "two")
        for k in ("id", "dump", "group", "radius"):
            assert np.array_equal(a[k], b[k]), k
        for k in ("position", "velocity"):
            err = np.abs(a[k] - b[k]).max()
            assert err == 0.0, f"{k} differs by {err:.3g}"
        assert ser.sim.contact_count() == contacts_par
        assert ser.sim.resting_count() == resting_par
        if option == "periodic resting":  # more than the held face layer rests
            assert resting_par > int(np.count_nonzero(b["group"] == fd.FIXED_GROUP)), resting_par
        assert res_ser["steps"] == res_par["steps"] and res_ser["dumps"] == res_par["dumps"]
        assert held.min() > 0, f"particles per rank {held.tolist()}"
        if option.startswith("periodic"):
            assert np.all((a["position"][:, 1] >= 0.0) & (a["position"][:, 1] < 1.5))
        else:
            assert all(d["tip"] is not None for d in res_ser["dumps"])
    dom.barrier()
