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


TIP = ["segregation.release_batches=4", "segregation.release_time=0.2", 'segregation.release_order="tip"',
       "segregation.release_speed=0.4"]


def _tip_angles(sc, x, column_height):
    """By hand: the angle the bucket turns through before it lifts each centre above its down-slope rim,
    atan((z_rim - z) / (R - u)), u down the slope from the bucket's axis (scenarios/bucket.py)."""
    sg = sc.cfg["segregation"]
    z_rim = sc.z_floor + sg["drop_height"] + max(sg["bucket_height"], column_height)
    u = (x[:, 0] - sc.bucket_xy[0]) * sc.wall_n[0] + (x[:, 1] - sc.bucket_xy[1]) * sc.wall_n[1]
    return np.arctan((z_rim - x[:, 2]) / (0.5 * sg["bucket_diameter"] - u))


def _by_gid(sim, first, count):
    """Rows of the locals whose gids are first .. first + count - 1, in gid order."""
    s = sim.state
    g = s.gid[: s.n_local]
    rows = np.flatnonzero((g >= first) & (g < first + count))
    return rows[np.argsort(g[rows])]


def _worst_overlap(sim) -> float:
    """The largest overlap between two particles over the smaller radius (all pairs, by hand)."""
    s = sim.state
    x, r = s.x[: s.n_local], s.radius[: s.n_local]
    ov = r[:, None] + r[None] - np.linalg.norm(x[:, None] - x[None], axis=2)
    np.fill_diagonal(ov, -np.inf)
    return float(np.max(ov / np.minimum(r[:, None], r[None])))


def test_a_tipped_bucket_empties_from_the_top_at_the_wall_to_the_bottom_at_the_rim():
    """``segregation.release_order = "tip"``: the parts go in the order of the angle at which the tipping bucket
    lifts them above its down-slope rim (computed here by hand), the first at the dump's time, each at
    T (theta_k - theta_0) / (90 deg - theta_0) after it (theta_k: the part's smallest angle), all of them by
    release_time, each thrown down the slope at release_speed; the first part is the top on the wall side, the
    last holds the bottom at the rim. The whole content is in the run from the dump on: the waiting parts are
    held fixed where they lie (group 1, not moved by a single bit) until their time, so that no part is
    inserted onto rock that left before it: the overlaps stay those of soft contacts (before, parts inserted
    late overlapped the first ones by up to 2.4 radii). Stepped with the scenario's hook every 50 steps, as a
    run is."""
    from scenarios.segregation import BUCKET_GROUP
    sc = _sc(TIP)
    sc.setup()
    assert sc.cfg["simulation"]["fixed_group"] == BUCKET_GROUP
    sim = sc.build()
    sch = sim.schedule
    n_all = sch["dumps"][0]["particles"]
    assert sim.state.n_local == n_all
    first = sch["dumps"][0]["first_gid"]
    counts = [sch["pending"][0]["first_gid"] - first] + [p["count"] for p in sch["pending"]]
    assert counts == [len(a) for a in np.array_split(np.zeros(n_all), 4)]
    firsts = [first] + [p["first_gid"] for p in sch["pending"]]
    assert firsts == list(first + np.cumsum([0] + counts[:-1]))
    rows = [_by_gid(sim, f, c) for f, c in zip(firsts, counts)]
    s = sim.state
    parts = [s.x[i].copy() for i in rows]
    theta = [_tip_angles(sc, p, sch["dumps"][0]["column_height_m"]) for p in parts]
    assert all(theta[k].max() <= theta[k + 1].min() for k in range(3))
    assert 0.0 < theta[0].min() and theta[3].max() < 0.5 * np.pi
    t0 = theta[0].min()
    want = [0.2 * (th.min() - t0) / (0.5 * np.pi - t0) for th in theta]
    assert [p["t"] for p in sch["pending"]] == pytest.approx(want[1:], rel=1e-12)
    assert 0.0 < want[1] < want[2] < want[3] <= 0.2
    every = np.concatenate(parts)
    u = (every[:, :2] - sc.bucket_xy) @ sc.wall_n[:2]
    assert np.mean((parts[0][:, :2] - sc.bucket_xy) @ sc.wall_n[:2]) < np.mean(u)      # the wall side first
    assert np.mean(parts[0][:, 2]) > np.mean(every[:, 2]) > np.mean(parts[3][:, 2])    # the top first
    assert np.argmin(every[:, 2]) >= len(every) - len(parts[3])                          # the bottom last
    throw = 0.4 * sc.wall_n
    assert np.array_equal(s.v[rows[0]], np.tile(throw, (counts[0], 1))) and not s.group[rows[0]].any()
    for i in rows[1:]:
        assert np.all(s.group[i] == BUCKET_GROUP) and not s.v[i].any()
    hook, released, hooks, worst = sc._hook(), [0.0], [0.0], 0.0
    while sch["pending"] or sim.time < 0.25:
        waiting = len(sch["pending"])
        sim.step(50)
        s = sim.state
        for k in range(len(released), 4):   # held: not moved by a bit
            assert np.array_equal(s.x[_by_gid(sim, firsts[k], counts[k])], parts[k])
        hook(sim)
        worst = max(worst, _worst_overlap(sim))
        if len(sch["pending"]) < waiting:
            released.append(sim.time)
            i = _by_gid(sim, firsts[len(released) - 1], counts[len(released) - 1])
            assert np.array_equal(sim.state.v[i], np.tile(throw, (i.size, 1))) and not sim.state.group[i].any()
        hooks.append(sim.time)
    assert sim.state.n_local == n_all and not sim.state.group[: n_all].any()
    for t, w in zip(released[1:], want[1:]):   # at the first hook at or after its time
        k = hooks.index(t)
        assert hooks[k - 1] < w - 1e-12 and w - 1e-12 <= t
    assert sch["dumps"][0]["batch_times_s"] == pytest.approx(released)
    assert worst < 0.25, worst
    assert "as the bucket tips down the slope over 0.2 s" in sc._dump_choice()


def test_stopped_while_a_tipped_bucket_empties_continues_bit_for_bit(tmp_path):
    """A tipped bucket stopped with parts still held in it: the checkpoint keeps their gids and times and the
    particles their group, and the run continues to the last bit as the run straight through."""
    toml = HERE / "segregation.toml"
    base = [s for s in SMALL if not s.startswith("simulation.duration")] + TIP

    def run(out, duration):
        sets = base + [f"simulation.duration={duration}"]
        return cli.main(["run", str(toml), "--out", str(out), *[a for s in sets for a in ("--set", s)]])
    straight, part = tmp_path / "straight", tmp_path / "part"
    assert run(straight, 0.5) == EXIT_CHECKS
    run(part, 0.1)
    waiting = json.loads((part / "results.json").read_text())["schedule"]["pending"]
    assert waiting and all({"first_gid", "count", "t"} == set(p) for p in waiting)
    assert run(part, 0.5) == EXIT_CHECKS
    with h5py.File(straight / "final.h5") as a, h5py.File(part / "final.h5") as b:
        for k in ("id", "position", "velocity", "dump", "group"):
            assert np.array_equal(a[k][()], b[k][()]), k
        assert not b["group"][()].any()  # every part let go
    ra, rb = (json.loads((d / "results.json").read_text()) for d in (straight, part))
    assert ra["dumps"] == rb["dumps"] and ra["sections"] == rb["sections"]


def test_a_tipped_bucket_refuses_another_fixed_group():
    with pytest.raises(ConfigError, match="simulation.fixed_group: a tipped bucket"):
        _sc(TIP + ["simulation.fixed_group=3"]).setup()


def test_tip_needs_parts():
    with pytest.raises(ConfigError, match="segregation.release_order: \"tip\" needs segregation.release_batches > 1"):
        _sc(['segregation.release_order="tip"', "segregation.release_batches=1"]).setup()


#: the keys added since run folders were saved without them, and the values those runs ran with
LATER = {"segregation": {"surface": "ridge", "surface_bands": 3, "pile_height": "top", "release_order": "bottom"},
         "psd": {"cut_mm": None, "ggs_exponent": None, "ggs_dmax_mm": None}}


def test_a_run_saved_before_the_pour_and_section_keys_resumes_as_it_ran(tmp_path, capsys):
    """A checkpoint whose saved scenario lacks the keys of the tip release, the sections' surface and height
    and the specimen curve (as a run folder saved before them has it) resumes under today's preset and ends
    bit for bit as the run straight through, its schedule and sections too (LATER_KEYS: the bottom-first
    release, the ridge line, the highest top, the curve uncut); a resume asking for another value of one of them
    is refused with one line naming it."""
    from pardem import checkpoint
    from pardem.config import LATER_KEYS
    assert {f"{s}.{k}": v for s, kv in LATER.items() for k, v in kv.items()}.items() <= LATER_KEYS.items()
    toml = HERE / "segregation.toml"
    base = [s for s in SMALL if not s.startswith("simulation.duration")] + POUR

    def run(out, duration, extra=()):
        sets = base + [f"simulation.duration={duration}"] + list(extra)
        return cli.main(["run", str(toml), "--out", str(out), *[a for s in sets for a in ("--set", s)]])
    straight, part = tmp_path / "straight", tmp_path / "part"
    assert run(straight, 0.3) == EXIT_CHECKS
    run(part, 0.15)
    ck = checkpoint.load_latest(part)
    for section, keys in LATER.items():
        for k in keys:
            del ck["meta"]["config"][section][k]
    checkpoint.write(part, ck)
    assert "release_order" not in checkpoint.load_latest(part)["meta"]["config"]["segregation"]
    capsys.readouterr()
    assert run(part, 0.3, ['segregation.release_order="tip"']) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pardem: error: segregation.release_order: differs from the checkpoint") and "\n" not in err
    assert run(part, 0.3) == EXIT_CHECKS
    with h5py.File(straight / "final.h5") as a, h5py.File(part / "final.h5") as b:
        for k in ("id", "position", "velocity", "dump"):
            assert np.array_equal(a[k][()], b[k][()]), k
    ra, rb = (json.loads((d / "results.json").read_text()) for d in (straight, part))
    assert ra["dumps"] == rb["dumps"] and ra["sections"] == rb["sections"]
    assert ra["sections_by_dump"] == rb["sections_by_dump"] and rb["measure"]["surface_rule"] == "ridge"
    assert sum(v["mass_kg"] for v in rb["sections_by_dump"]["S1"].values()) == \
        pytest.approx(rb["sections"]["S1"]["mass_kg"], rel=1e-12)


def test_post_on_a_results_file_saved_before_the_surface_keys_measures_the_ridge():
    """results.json and config.json of a run saved before ``segregation.surface`` and ``pile_height``: its
    ``measure`` and [segregation] lack them, and ``pardem post`` measures from the ridge line and the highest
    top, as the run did."""
    from scenarios.segregation_post import surface_args, surface_rules
    old_measure = {"bin_width_m": 0.02, "surface_depth_m": 0.1, "rule": "centre"}
    assert surface_args(old_measure) == {"surface": "ridge", "bands": 3, "height": "top"}
    assert surface_args({**surface_rules({"surface_depth": 0.1}), **old_measure}) == surface_args(old_measure)
