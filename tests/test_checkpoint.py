"""Checkpoint files: complete round trip, two generations written atomically, damage detected on load."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from checkpoint_cases import write_bed
from pardem import checkpoint
from pardem.runner import run
from pardem.simulation import Simulation
from pardem.state import PER_PARTICLE

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def bed(tmp_path):
    sim = Simulation.from_toml(write_bed(tmp_path / "case", 1.0))
    sim.step(120)
    sim.rng.random(3)
    sim.schedule = {"next_dump": 4, "dumps": [[0.1, 2], [0.2, 3]]}
    return sim


def test_round_trip_holds_the_whole_state(bed, tmp_path):
    checkpoint.save(bed, tmp_path, {"next_snapshot": 3})
    ck = checkpoint.load(tmp_path / checkpoint.LATEST)
    m, a = ck["meta"], ck["arrays"]
    s = bed.state
    by_gid = np.argsort(s.gid[: s.n_local])  # storage is in (code, gid) order; a checkpoint in gid order
    assert np.any(s.code != 0) and not np.array_equal(by_gid, np.arange(s.n_local))
    for f in PER_PARTICLE:
        assert np.array_equal(a[f"particles/{f}"], getattr(s, f)[: s.n_local][by_gid]), f
        assert a[f"particles/{f}"].dtype == getattr(s, f).dtype
    keys, hist = bed.nlist.history_table()
    assert len(keys) > 5 and np.array_equal(a["contacts/key"], keys) and np.array_equal(a["contacts/history"], hist)
    assert np.any(s.wall_hist != 0.0)
    assert np.array_equal(a["walls/geometry"], bed.walls.geom) and np.array_equal(a["walls/velocity"],
                                                                                  bed.walls.velocity)
    assert m["time"] == bed.time and m["steps"] == 120 and m["dt"] == bed.dt and m["dt_stale"] == bed._dt_stale
    assert m["rng"] == bed.rng.bit_generator.state and m["schedule"] == bed.schedule
    assert m["config"] == bed.cfg and m["runner"] == {"next_snapshot": 3} and m["ranks"] == 1
    assert m["order_grid"] == list(bed.order.grid)
    restored = checkpoint.restore(ck, m["config"])
    assert restored.rng.random() == bed.rng.random()


def test_two_generations_and_no_temporary_left(bed, tmp_path):
    checkpoint.save(bed, tmp_path)
    bed.step(10)
    checkpoint.save(bed, tmp_path)
    bed.step(10)
    checkpoint.save(bed, tmp_path)
    assert checkpoint.load(tmp_path / checkpoint.LATEST)["meta"]["steps"] == 140
    assert checkpoint.load(tmp_path / checkpoint.PREVIOUS)["meta"]["steps"] == 130
    assert sorted(p.name for p in tmp_path.glob("checkpoint*")) == [checkpoint.LATEST, checkpoint.PREVIOUS]


def _two_generations(bed, tmp_path):
    checkpoint.save(bed, tmp_path)
    bed.step(10)
    checkpoint.save(bed, tmp_path)
    return tmp_path / checkpoint.LATEST


def test_truncated_newest_falls_back_to_previous(bed, tmp_path):
    latest = _two_generations(bed, tmp_path)
    data = latest.read_bytes()
    latest.write_bytes(data[: len(data) // 2])
    lines = []
    ck = checkpoint.load_latest(tmp_path, log=lines.append)
    assert ck["meta"]["steps"] == 120
    assert len(lines) == 1 and "checkpoint.h5: unreadable" in lines[0] and "using checkpoint.prev.h5" in lines[0]


def test_flipped_data_byte_is_detected_by_the_checksum(bed, tmp_path):
    latest = _two_generations(bed, tmp_path)
    with h5py.File(latest, "r") as f:
        offset = f["particles/x"].id.get_offset()  # raw data of positions: the HDF5 structure stays valid
    raw = bytearray(latest.read_bytes())
    raw[offset + 17] ^= 0x01  # one bit of one coordinate
    latest.write_bytes(bytes(raw))
    with pytest.raises(checkpoint.CheckpointError, match="checksum mismatch"):
        checkpoint.load(latest)
    lines = []
    assert checkpoint.load_latest(tmp_path, log=lines.append)["meta"]["steps"] == 120
    assert "checksum mismatch" in lines[0]


def test_missing_newest_uses_previous(bed, tmp_path):
    latest = _two_generations(bed, tmp_path)
    latest.unlink()  # e.g. killed between the two renames of a write
    lines = []
    assert checkpoint.load_latest(tmp_path, log=lines.append)["meta"]["steps"] == 120 and len(lines) == 1


def test_both_damaged_is_one_clear_error(tmp_path):
    toml = write_bed(tmp_path, 0.002, "checkpoint_every_steps = 10")
    out = tmp_path / "out"
    run(Simulation.from_toml(toml), out, progress=False)
    for name in (checkpoint.LATEST, checkpoint.PREVIOUS):
        p = out / name
        p.write_bytes(p.read_bytes()[:1000])
    with pytest.raises(checkpoint.CheckpointError, match="no usable checkpoint"):
        checkpoint.load_latest(out)
    r = subprocess.run([sys.executable, "-m", "pardem", "run", str(toml), "--out", str(out)], capture_output=True,
                       env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}, timeout=120)
    err = r.stderr.decode()
    assert r.returncode == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("pardem: error: ") and "no usable checkpoint" in err and "--fresh" in err


def test_resume_from_previous_generation_reproduces_the_run(tmp_path):
    """A damaged newest checkpoint: the run resumes from the one before and still ends bit-identical."""
    toml = write_bed(tmp_path, 0.02, "checkpoint_every_steps = 60\ninterval = 0.005")
    out = tmp_path / "out"
    run(Simulation.from_toml(toml), out, progress=False)
    with h5py.File(out / "final.h5", "r") as f:
        x_end, key_end, step_end = f["position"][()], f["contacts/key"][()], f.attrs["step"]
    # the final checkpoint is the newest; damaged, the resume starts from the periodic one before it
    prev_step = checkpoint.load(out / checkpoint.PREVIOUS)["meta"]["steps"]
    latest = out / checkpoint.LATEST
    latest.write_bytes(latest.read_bytes()[:-100])
    lines = []
    cfg = Simulation.from_toml(toml).cfg
    sim = checkpoint.resume(out, cfg, log=lines.append)
    assert sim.steps == prev_step < step_end and len(lines) == 1
    run(sim, out, progress=False)
    with h5py.File(out / "final.h5", "r") as f:
        assert f.attrs["step"] == step_end
        assert np.array_equal(f["position"][()], x_end) and np.array_equal(f["contacts/key"][()], key_end)
