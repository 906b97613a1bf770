"""Continuing from a checkpoint reproduces the uninterrupted run bit for bit (same rank count: one here).

The bed (tests/checkpoint_cases.py) has friction and rolling history on ball-ball and ball-wall contacts, a
moving wall, an automatic timestep that changes during the run and frequent neighbour rebuilds, so a restart that
lost or reordered any of them would show in np.array_equal.
"""
from __future__ import annotations

import h5py
import numpy as np
import pytest

from checkpoint_cases import write_bed
from pardem import checkpoint
from pardem.runner import run
from pardem.simulation import Simulation
from pardem.state import PER_PARTICLE, ParticleState
from postproc import open_run

N = 1000
HALF = 430  # not a multiple of AUTO_STEP_INTERVAL: the restart falls between two timestep re-evaluations


def _same_sim(a, b):
    for f in PER_PARTICLE:
        assert np.array_equal(getattr(a.state, f)[: a.state.n_local], getattr(b.state, f)[: b.state.n_local]), f
    ka, ha = a.nlist.history_table()
    kb, hb = b.nlist.history_table()
    assert np.array_equal(ka, kb) and np.array_equal(ha, hb)
    assert a.time == b.time and a.steps == b.steps and a.dt == b.dt
    assert np.array_equal(a.walls.geom, b.walls.geom)
    assert a.rng.bit_generator.state == b.rng.bit_generator.state


def test_half_restart_half_equals_straight(tmp_path):
    toml = write_bed(tmp_path, 1.0)
    straight = Simulation.from_toml(toml)
    straight.rng.random(5)
    dt0 = straight.dt
    straight.step(N)
    assert straight.dt != dt0, "the automatic step should change during the run"
    assert straight.contact_count() > 10 and straight.n_wall_contacts > 5
    assert straight.nlist.builds > 20

    first = Simulation.from_toml(toml)
    first.rng.random(5)
    first.step(HALF)
    first.schedule = {"next_dump": 2}
    checkpoint.save(first, tmp_path)
    del first
    ck = checkpoint.load_latest(tmp_path)
    resumed = checkpoint.restore(ck, ck["meta"]["config"])
    assert resumed.steps == HALF and resumed.schedule == {"next_dump": 2}
    resumed.step(N - HALF)
    straight.schedule = {"next_dump": 2}
    _same_sim(straight, resumed)


def test_restart_with_stale_automatic_step_after_insertion(tmp_path):
    """Particles inserted just before the checkpoint: the step is re-evaluated at the next rebuild, after the
    restart exactly as in the straight run."""
    toml = write_bed(tmp_path, 1.0)

    def insert(sim):
        s = ParticleState.from_spheres([1000, 1001], [[0.01, 0.01, 0.05], [0.02, 0.02, 0.05]], [0.0029, 0.0015],
                                       2650.0, n_walls=sim.walls.n)
        sim.add_particles(s)

    straight = Simulation.from_toml(toml)
    straight.step(HALF)
    insert(straight)
    dt_before = straight.dt
    straight.step(1)
    assert straight.dt < dt_before, "the small inserted sphere lowers the automatic step"
    straight.step(299)
    first = Simulation.from_toml(toml)
    first.step(HALF)
    insert(first)
    assert first._dt_stale
    checkpoint.save(first, tmp_path)
    ck = checkpoint.load_latest(tmp_path)
    resumed = checkpoint.restore(ck, ck["meta"]["config"])
    resumed.step(300)
    _same_sim(straight, resumed)


def _final(path):
    with h5py.File(path, "r") as f:
        out = {k: f[k][()] for k in ("id", "position", "velocity", "angular_velocity", "wall_history",
                                     "wall_geometry")}
        out["key"] = f["contacts/key"][()]
        out["history"] = f["contacts/history"][()]
        out["time"] = f.attrs["time"]
        out["step"] = f.attrs["step"]
    return out


def _snapshot_times(run_dir):
    ds = open_run(run_dir)
    return ds["time"].values, ds["step"].values


def _assert_same_final(a, b):
    fa, fb = _final(a), _final(b)
    for k in fa:
        assert np.array_equal(fa[k], fb[k]), k


def test_extend_a_finished_run_with_a_longer_duration(tmp_path):
    """Run to D/2, then resume with duration D: final state and snapshot series equal the run straight to D."""
    d = 0.06
    extra = "interval = 0.005\ncheckpoint_every_steps = 97"
    toml_full = write_bed(tmp_path / "straight", d, extra)
    run(Simulation.from_toml(toml_full), tmp_path / "straight", progress=False)

    toml_half = write_bed(tmp_path / "ext", d / 2, extra)
    s1 = run(Simulation.from_toml(toml_half), tmp_path / "ext", progress=False)
    assert not s1["complete"]
    toml_long = write_bed(tmp_path / "ext", d, extra)  # same scenario, longer duration
    cfg = Simulation.from_toml(toml_long).cfg
    sim = checkpoint.resume(tmp_path / "ext", cfg)
    assert sim is not None and sim.time == s1["time"]
    s2 = run(sim, tmp_path / "ext", progress=False)
    assert s2["resumed"] == (s1["time"], s1["step"])
    _assert_same_final(tmp_path / "straight" / "final.h5", tmp_path / "ext" / "final.h5")
    ta, sa = _snapshot_times(tmp_path / "straight")
    tb, sb = _snapshot_times(tmp_path / "ext")
    assert np.array_equal(ta, tb) and np.array_equal(sa, sb)
    assert len(np.unique(sb)) == len(sb)  # no duplicates
    # no gaps: one snapshot per interval, at or just after its nominal time k * interval (run_to may overshoot
    # by a few steps when the automatic step changes inside a chunk: 10% of the interval is ~10 steps here)
    k = np.arange(len(ta))
    assert len(ta) == int(d / 0.005 + 1e-9) + 1
    assert np.all(ta >= k * 0.005 - 1e-9) and np.all(ta - k * 0.005 < 0.1 * 0.005)

    # resuming the complete run again does nothing
    sim = checkpoint.resume(tmp_path / "ext", cfg)
    s3 = run(sim, tmp_path / "ext", progress=False)
    assert s3["complete"] and s3["steps"] == 0


def test_resume_refuses_physics_changes(tmp_path, base_config):
    base_config["particles"] = [{"radius": 0.01, "density": 2000.0, "position": [0.0, 0.0, 0.05]}]
    sim = Simulation.from_dict(base_config)
    run(sim, tmp_path, progress=False)
    changed = Simulation.from_dict(base_config, overrides=["contact.friction=0.3"]).cfg
    from pardem.errors import ConfigError
    with pytest.raises(ConfigError) as e:
        checkpoint.resume(tmp_path, changed)
    assert e.value.key == "contact.friction" and "--fresh" in str(e.value)
    moved = Simulation.from_dict(base_config, overrides=["walls.0.point=[0, 0, -0.1]"]).cfg
    with pytest.raises(ConfigError) as e:
        checkpoint.resume(tmp_path, moved)
    assert e.value.key == "walls[0].point"
    shorter = Simulation.from_dict(base_config, overrides=["simulation.duration=0.05"]).cfg
    with pytest.raises(ConfigError) as e:
        checkpoint.resume(tmp_path, shorter)
    assert e.value.key == "simulation.duration"
    # output settings and a longer duration may change
    ok = Simulation.from_dict(base_config, overrides=["simulation.duration=0.2", "output.interval=0.01",
                                                      "output.checkpoint_every_steps=10"]).cfg
    sim = checkpoint.resume(tmp_path, ok)
    assert sim.cfg["simulation"]["duration"] == 0.2 and sim.cfg["output"]["interval"] == 0.01


def test_hook_calls_at_fixed_step_numbers(tmp_path, base_config):
    """The hook runs at multiples of hook_every whatever the snapshot interval, so a restart or another
    output.interval calls it at the same steps."""
    base_config["particles"] = [{"radius": 0.01, "density": 2000.0, "position": [0.0, 0.0, 0.05]}]
    base_config["simulation"]["timestep"] = 5e-5
    seen = {}
    for interval in (0.0033, 0.0071):
        sim = Simulation.from_dict(base_config, overrides=[f"output.interval={interval}"])
        calls = []
        run(sim, tmp_path / str(interval), progress=False, hook=lambda s: calls.append(s.steps), hook_every=7)
        seen[interval] = calls
    assert seen[0.0033] == seen[0.0071] == list(range(7, 2001, 7))


def test_unreadable_snapshots_file_is_set_aside(tmp_path, capsys):
    """A run killed in the middle of a snapshot write may leave snapshots.h5 unreadable: the resumed run keeps
    it as snapshots.damaged.h5 (one line says so) and starts a new series at the checkpoint."""
    toml = write_bed(tmp_path, 0.01, "interval = 0.0025")
    run(Simulation.from_toml(toml), tmp_path, progress=False)
    snaps = tmp_path / "snapshots.h5"
    snaps.write_bytes(snaps.read_bytes()[:300])
    cfg = Simulation.from_toml(write_bed(tmp_path, 0.02, "interval = 0.0025")).cfg
    sim = checkpoint.resume(tmp_path, cfg)
    run(sim, tmp_path, progress=False)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "moved to snapshots.damaged.h5" in err[0]
    assert (tmp_path / "snapshots.damaged.h5").stat().st_size == 300
    t, _ = _snapshot_times(tmp_path)
    assert len(t) == 4 and t[0] > 0.0125 - 1e-9  # the series restarts after the checkpoint at t = 0.01 s


def test_particle_file_may_move_but_not_change(tmp_path):
    toml = write_bed(tmp_path / "a", 0.004)
    run(Simulation.from_toml(toml), tmp_path / "out", progress=False)
    moved = write_bed(tmp_path / "b", 0.008)  # the same bed.csv, in another folder
    sim = checkpoint.resume(tmp_path / "out", Simulation.from_toml(moved).cfg)
    assert sim is not None and sim.cfg["particles"][0]["file"] == str(tmp_path / "b" / "bed.csv")
    csv = tmp_path / "b" / "bed.csv"
    csv.write_text(csv.read_text().replace("\n2,", "\n2000,", 1))
    from pardem.errors import ConfigError
    with pytest.raises(ConfigError) as e:
        checkpoint.resume(tmp_path / "out", Simulation.from_toml(moved).cfg)
    assert e.value.key == "particles[0].file"
