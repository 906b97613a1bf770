"""A segregation bucket emptied from its bottom (``segregation.release_batches`` layers over
``segregation.release_time``): the layers go in by height, the lowest first, at their times, every particle of
the bucket once with its dump tag and the bucket's mass; a run stopped while a bucket is emptying continues bit
for bit; a bad combination of the keys is one line naming the key."""
from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from pardem import cli
from pardem.errors import EXIT_CHECKS, ConfigError
from scenarios import Scenario
from test_scenario_segregation import HERE, SMALL

POUR = ["segregation.release_batches=3", "segregation.release_time=0.3"]


def _sc(extra=()):
    return Scenario.from_toml(HERE / "segregation.toml", SMALL + POUR + list(extra))


def test_the_lowest_layer_goes_first_and_the_rest_waits():
    sc = _sc()
    sc.setup()
    sim = sc.build()
    sch = sim.schedule
    n = sim.state.n_local
    first_top = float(np.max(sim.state.x[:n, 2]))
    pending = [np.asarray(p["x"]) for p in sch["pending"]]
    assert len(pending) == 2 and n > 0
    assert first_top <= np.min(pending[0][:, 2]) and np.max(pending[0][:, 2]) <= np.min(pending[1][:, 2])
    sizes = [n] + [p.shape[0] for p in pending]
    assert max(sizes) - min(sizes) <= 1 and sum(sizes) == sch["dumps"][0]["particles"]
    assert sch["next_batch_s"] == pytest.approx(0.1) and sch["dumps"][0]["batch_times_s"] == [0.0]
    json.dumps(sch)  # the waiting layers are plain JSON, for the checkpoint


def test_a_thrown_layer_keeps_its_horizontal_speed_in_free_fall():
    """``segregation.release_speed``: the content leaves the bucket moving away from the side wall (along its
    normal). In free fall PFC local damping acts per component on the net force, which is vertical, so the
    horizontal velocity stays exactly what it was while the vertical one grows (downwards)."""
    sc = _sc(["segregation.release_speed=0.4"])
    sc.setup()
    sim = sc.build()
    n = sim.state.n_local
    want = 0.4 * sc.wall_n
    assert abs(np.linalg.norm(want[:2]) - 0.4) < 1e-12 and want[2] == 0.0
    assert np.array_equal(sim.state.v[:n], np.tile(want, (n, 1)))
    sim.step(200)  # a few ms: the bucket's content still falls apart from the floor and from each other
    v = sim.state.v[: sim.state.n_local]
    assert np.allclose(v[:, :2], want[:2], rtol=0, atol=1e-12) and np.all(v[:, 2] < 0)
    still = _sc()
    still.setup()
    s2 = still.build()
    assert not s2.state.v[: s2.state.n_local].any()  # the default: at rest


def test_poured_run_tags_every_layer_and_keeps_the_mass(tmp_path):
    out = tmp_path / "pour"
    res = _sc().execute(out, progress=False)
    assert res["at_rest"] and all(c["passed"] for c in res["checks"]), res["checks"]
    with h5py.File(out / "final.h5") as f:
        gid, tag, m = f["id"][()], f["dump"][()], f["mass"][()]
    assert len(np.unique(gid)) == gid.size == sum(d["particles"] for d in res["dumps"])
    for d in res["dumps"]:
        t = np.asarray(d["batch_times_s"]) - d["time_s"]
        # released at the first scenario hook (every 50 steps) at or after its time: within 0.01 s
        assert t.size == 3 and np.all(t >= [0.0, 0.1 - 1e-12, 0.2 - 1e-12]) and np.all(t - [0.0, 0.1, 0.2] < 0.01)
        assert m[tag == d["dump"]].sum() == pytest.approx(d["mass_kg"], rel=1e-12)
    assert "in 3 layers by height, the lowest first, over 0.3 s" in res["dump_choice"]
    assert res["schedule"]["pending"] == []


# to rest (8 s, slow), and in the quick pass to 0.5 s: the first bucket emptied, the pile not at rest (its checks fail)
@pytest.mark.parametrize("end, status", [pytest.param(8.0, 0, marks=pytest.mark.slow, id="to rest"),
                                         pytest.param(0.5, EXIT_CHECKS, id="its first bucket emptied")])
def test_stopped_while_a_bucket_empties_continues_bit_for_bit(tmp_path, end, status):
    toml = HERE / "segregation.toml"
    base = [s for s in SMALL if not s.startswith("simulation.duration")] + POUR
    straight, part = tmp_path / "straight", tmp_path / "part"
    def run(out, duration):
        sets = base + [f"simulation.duration={duration}"]
        return cli.main(["run", str(toml), "--out", str(out), *[a for s in sets for a in ("--set", s)]])
    assert run(straight, end) == status
    # 0.15 s: the first bucket's second layer is in, its third still waits in the checkpoint's schedule
    run(part, 0.15)
    assert len(json.loads((part / "results.json").read_text())["schedule"]["pending"]) == 1
    assert run(part, end) == status
    with h5py.File(straight / "final.h5") as a, h5py.File(part / "final.h5") as b:
        for k in ("id", "position", "velocity", "dump"):
            assert np.array_equal(a[k][()], b[k][()]), k
    ra, rb = (json.loads((d / "results.json").read_text()) for d in (straight, part))
    assert ra["dumps"] == rb["dumps"] and ra["sections"] == rb["sections"]


@pytest.mark.parametrize("extra, words", [
    (["segregation.release_time=0.0"], "segregation.release_time: must be > 0 when segregation.release_batches > 1"),
    (["segregation.release_time=0.9"], "segregation.release_time: must not exceed segregation.min_interval"),
])
def test_bad_pour_keys_name_the_key(extra, words):
    with pytest.raises(ConfigError) as e:
        _sc(extra).setup()
    assert words in str(e.value)
