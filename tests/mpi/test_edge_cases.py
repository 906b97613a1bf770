"""Edge cases of the slab decomposition on 2 ranks: an empty rank, particles exactly on the boundary,
snapshots independent of the rank count, outflow deletion."""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from decomposition import make_domain
from decomposition.slab import owner
from pardem import config as cfgmod
from pardem.domain import SerialDomain
from pardem.runner import run
from pardem.simulation import Simulation
from postproc.io import open_run


def _column_raw(x0, n=6, r=0.005, decomposition=None):
    """A column of n spheres stacked at x = x0 on a floor, touching the one below."""
    parts = [{"radius": r, "density": 2500.0, "position": [x0 + 1e-4 * (k % 2), 0.0, r - 1e-5 + 2 * r * k]}
             for k in range(n)]
    return {
        "simulation": {"duration": 0.02, "gravity": [0.0, 0.0, -9.81]},
        "contact": {"model": "rrlinear", "effective_modulus": 1.0e7, "friction": 0.5, "rolling_friction": 0.1,
                    "local_damping": 0.2},
        "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}],
        "particles": parts,
        "decomposition": decomposition or {},
        "output": {"interval": 0.005},
    }


def _compare(raw, steps):
    ser = Simulation(cfgmod.validate(copy.deepcopy(raw)), domain=SerialDomain())
    par = Simulation(cfgmod.validate(copy.deepcopy(raw)), domain=make_domain())
    ser.step(steps)
    par.step(steps)
    g = par.gathered()
    if par.domain.is_root:
        # identical arithmetic: agreement to round-off at worst (1e-12 m)
        assert np.max(np.abs(g.x - ser.gathered().x)) <= 1e-12  # both in gid order
    assert par.contact_count() == ser.contact_count()
    return ser, par


def test_rank_without_particles():
    """Every particle on rank 0's side (x < 0): rank 1 holds nothing, yet steps, reduces and gathers."""
    raw = _column_raw(-0.5, decomposition={"lo": -1.0, "hi": 1.0, "initial_split": "even", "rebalance": False})
    ser, par = _compare(raw, 1500)
    n_here = par.domain.comm.allgather(par.state.n_local)
    assert n_here == [6, 0]
    assert par.contact_count() == 5
    assert par.n_particles == 6
    assert par.domain.sum(par.n_wall_contacts) == ser.n_wall_contacts == 1   # the column stands on the floor
    assert par.kinetic_energy() == pytest.approx(ser.kinetic_energy(), rel=1e-12)


def test_particles_exactly_on_the_boundary():
    """The column stands exactly on the boundary x = 0: the spheres at x = 0 belong to rank 1 (the upper
    slab), those at x = 1e-4 too; the ghosts make every contact with rank 0's side appear on both ranks."""
    raw = _column_raw(0.0, decomposition={"lo": -1.0, "hi": 1.0, "initial_split": "even", "rebalance": False})
    raw["particles"].append({"radius": 0.005, "density": 2500.0, "position": [-0.0101, 0.0, 0.005]})
    start = Simulation(cfgmod.validate(copy.deepcopy(raw)), domain=make_domain())
    assert start.domain.comm.allgather(start.state.n_local) == [1, 6]
    ser, par = _compare(raw, 1500)
    assert list(par.domain.bounds) == [0.0]
    # later each rank owns the spheres whose centre lay in its slab at the last exchange: the column's spheres
    # at x = 0 settle to x = -3e-7 ... -4e-9 m, and belong to rank 0 from the next rebuild on (the spatial
    # reorder's at step 1000 is one)
    assert np.all(owner(par.nlist.x_ref[:, 0], par.domain.bounds) == par.domain.rank)
    assert par.n_particles == 7


def test_empty_start_then_insertion():
    """No particles at the start (as early in a dump sequence): the slabs come from lo/hi; particles added
    later by every rank (the same ones, as a scenario's generator makes them) are kept once, by their owner."""
    raw = _column_raw(0.0, decomposition={"lo": -1.0, "hi": 1.0, "rebalance": False})
    raw["particles"] = []
    sim = Simulation(cfgmod.validate(raw), domain=make_domain())
    assert sim.n_particles == 0
    sim.step(5)
    from pardem.state import ParticleState
    new = ParticleState.from_spheres([10, 11, 12], [[-0.3, 0, 0.01], [0.0, 0, 0.01], [0.4, 0, 0.01]],
                                     [0.005] * 3, 2500.0, n_walls=1)
    sim.add_particles(new)
    sim.step(50)
    assert sim.n_particles == 3
    assert sim.domain.comm.allgather(sim.state.n_local) == [1, 2]


def test_snapshots_independent_of_rank_count(tmp_path, comm):
    """pardem run on 2 ranks writes the same dataset as on one: postproc.open_run reads them equal; its run.log is
    written by rank 0 alone."""
    raw = _column_raw(0.0)
    raw["particles"] += [{"radius": 0.004, "density": 2500.0, "position": [0.02 * k - 0.05, 0.0, 0.02]}
                         for k in range(6)]
    base = comm.bcast(str(tmp_path))
    ser = Simulation(cfgmod.validate(copy.deepcopy(raw)), domain=SerialDomain())
    if comm.rank == 0:
        run(ser, f"{base}/serial", progress=False)
    par = Simulation(cfgmod.validate(copy.deepcopy(raw)), domain=make_domain())
    run(par, f"{base}/parallel", progress=False)
    comm.barrier()
    if comm.rank == 0:
        a = open_run(f"{base}/serial")
        b = open_run(f"{base}/parallel")
        assert a.sizes == b.sizes and a.sizes["time"] == 5
        assert np.array_equal(a.particle.values, b.particle.values)
        for v in ("position", "velocity", "angular_velocity", "radius", "mass", "dump", "group"):
            # identical arithmetic on both: round-off at worst (1e-12 in SI units)
            assert np.allclose(a[v].values, b[v].values, rtol=0, atol=1e-12), v
        # the run log is rank 0's alone: one opening line (on 2 ranks), one start, one final progress line
        for folder, ranks in (("serial", 1), ("parallel", 2)):
            lines = (Path(base) / folder / "run.log").read_text().splitlines()
            assert lines[0].startswith("=== pardem ") and f"{ranks} rank(s)" in lines[0], lines
            assert [sum(ln.startswith(p) for ln in lines) for p in ("=== pardem ", "pardem: a new run", "t = 0 s: ")] \
                == [1, 1, 1], lines
            assert sum("(100.0%)" in ln for ln in lines) == 1 and "(100.0%)" in lines[-1], lines


def test_outflow_deleted_and_counted():
    """With delete_outflow, a sphere thrown out through hi is deleted on the rank that owns it, counted,
    and reported in the log line."""
    raw = _column_raw(-0.2, n=3, decomposition={"lo": -0.5, "hi": 0.5, "initial_split": "even",
                                                 "delete_outflow": True})
    raw["particles"].append({"radius": 0.005, "density": 2500.0, "position": [0.45, 0.0, 0.2],
                             "velocity": [5.0, 0.0, 0.0]})
    sim = Simulation(cfgmod.validate(copy.deepcopy(raw)), domain=make_domain())
    m0 = sim.total_mass()
    sim.run_to(0.03)
    g = sim.gathered()
    if sim.domain.is_root:  # one rank keeps the same domain bounds: the same sphere is deleted at the same step
        ser = Simulation(cfgmod.validate(copy.deepcopy(raw)), domain=SerialDomain())
        ser.run_to(0.03)
        assert ser.domain.outflow_deleted == 1 and ser.steps == sim.steps
        gs = ser.gathered()  # in gid order, as g
        assert np.array_equal(gs.gid, g.gid[: g.n_local])
        assert np.allclose(gs.x, g.x[: g.n_local], rtol=0, atol=1e-12)
    sim.domain.barrier()
    assert sim.n_particles == 3
    assert sim.total_mass() == pytest.approx(m0 * 3 / 4, rel=1e-12)
    assert sim.domain.sum(sim.domain.outflow_deleted) == 1
    sim.step(1)
    sim.force_rebuild()
    if sim.domain.is_root:
        assert "outflow deleted 1" in sim.domain.log_extra()
