"""bench/pair_counts.py, the cachegrind counts of the pair loop: the loops it runs under valgrind give
pair_forces's forces and moments to the last bit; a call's count per contact is the difference of two runs;
cachegrind's output and sysfs's cache sizes are read as they are written. Valgrind itself is not run here."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))

import pair_counts as pc  # noqa: E402
from pardem.forces import pair_forces  # noqa: E402
from test_pair_profile import _bed  # noqa: E402

CACHEGRIND_OUT = """desc: I1 cache:         32768 B, 64 B, 8-way associative
desc: D1 cache:         49152 B, 64 B, 12-way associative
desc: LL cache:         1048576 B, 64 B, 16-way associative
cmd: python bench/pair_counts.py --calls-only bed.npz pair_forces 6
events: Ir I1mr ILmr Dr D1mr DLmr Dw D1mw DLmw
fl=???
fn=0x0000000000401000
0 5 1 1 2 0 0 1 0 0
summary: 1000 10 5 400 40 20 100 10 4
"""


def test_the_counted_loops_give_pair_forces_forces(tmp_path):
    s, nl, hist, cp = _bed(seed=11)
    n = s.x.shape[0]
    a = {"x": s.x, "v": s.v, "w": s.w, "radius": s.radius, "mass": s.mass, "n_local": s.n_local, "pi": nl.pi,
         "pj": nl.pj, "ps": nl.shift, "hist": hist, "cp": cp, "dt": 1e-5, "rest": s.rest, "n": s.n_local}
    npz = tmp_path / "bed.npz"
    contacts = pc.write(a, npz)
    f, t, h = np.zeros((n, 3)), np.zeros((n, 3)), hist.copy()
    assert pair_forces(s.x, s.v, s.w, s.radius, s.mass, s.n_local, nl.pi, nl.pj, nl.shift, h, cp, 1e-5, f, t,
                       s.rest, np.zeros(n, np.bool_), np.zeros(n)) == contacts > 0
    for loop in pc.LOOPS:
        got_f, got_t = pc.calls(npz, loop, 1)
        assert np.array_equal(got_f, f) and np.array_equal(got_t, t), loop


def test_a_call_is_the_difference_of_two_runs_per_contact():
    one = {e: 1000.0 for e in pc.EVENTS}
    many = {e: 1000.0 + 4 * 50 * i for i, e in enumerate(pc.EVENTS)}
    got = pc.per_contact(one, many, n_calls=4, contacts=50)
    assert got == {e: float(i) for i, e in enumerate(pc.EVENTS)}


def test_cachegrind_output_is_read_by_its_events_line(tmp_path):
    ev = pc.summary_events(CACHEGRIND_OUT)
    assert ev["Ir"] == 1000 and ev["Dr"] == 400 and ev["D1mr"] == 40 and ev["DLmr"] == 20 and ev["DLmw"] == 4
    with pytest.raises(ValueError, match="not a cachegrind output file"):
        pc.summary_events("events: Ir\n")


def _cache(root: Path, index: int, level: int, kind: str, size: str, ways: int) -> None:
    d = root / f"index{index}"
    d.mkdir(parents=True)
    for name, value in (("level", level), ("type", kind), ("size", size), ("ways_of_associativity", ways),
                        ("coherency_line_size", 64)):
        (d / name).write_text(f"{value}\n")


def test_the_simulated_caches_are_the_host_cores_own(tmp_path):
    _cache(tmp_path, 0, 1, "Data", "48K", 12)
    _cache(tmp_path, 1, 1, "Instruction", "32K", 8)
    _cache(tmp_path, 2, 2, "Unified", "1024K", 16)
    _cache(tmp_path, 3, 3, "Unified", "32M", 16)
    assert pc.cache_level(1, tmp_path) == (48 * 1024, 12, 64)
    assert pc.cache_level(2, tmp_path) == (1024 * 1024, 16, 64)
    assert pc.cache_level(3, tmp_path) == (32 * 1024 ** 2, 16, 64)
    with pytest.raises(RuntimeError, match="no level-4 data cache"):
        pc.cache_level(4, tmp_path)


def test_the_table_gives_each_loop_a_row():
    row = {"bed": "bed_20k.toml", "chunk": 64, "cache": "D1 48 KiB 12-way, L2 1024 KiB 16-way",
           "per_contact": {"pair_forces": dict(zip(pc.EVENTS, (582.4, 173.6, 59.0, 4.5, 2.5, 2.4, 0.906)))}}
    table = pc.markdown([row, {**row, "commit": "623a506"}]).splitlines()
    # a row recorded before the commit was
    assert table[2] == ("| bed_20k | L2 1024 KiB 16-way | pair_forces | 64 | - | 582.4 | 173.6 | 59.0 | 4.5 | 2.5 | "
                        "2.4 | 0.906 |")
    assert table[3].startswith("| bed_20k | L2 1024 KiB 16-way | pair_forces | 64 | 623a506 | 582.4 |")


def test_a_recorded_result_is_added_to_the_list_with_its_bed_by_name(tmp_path, capsys):
    import json
    import pair_profile as pp
    record = tmp_path / "counts.json"
    for i in range(2):
        assert pp.printed_result({"bed": f"/somewhere/bed_{i}.toml", "n": i}, record) == 0
    assert json.loads(record.read_text()) == [{"bed": "bed_0.toml", "n": 0}, {"bed": "bed_1.toml", "n": 1}]
    assert json.loads(capsys.readouterr().out.splitlines()[1]) == {"bed": "/somewhere/bed_1.toml", "n": 1}


def test_a_kernel_compiled_in_the_counted_process_is_named(tmp_path, monkeypatch):
    """A counted run that compiles counts the compiler: ``compiled_here`` names the kernel that missed the cache
    (a new module's) and not one loaded from it (the same module imported again)."""
    import importlib

    import numba.core.config
    (tmp_path / "toy_kernel.py").write_text("import numba\n\n@numba.njit(cache=True)\ndef twice(x):\n"
                                            "    return 2.0 * x\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(numba.core.config, "CACHE_DIR", str(tmp_path / "cache"))  # not pardem's own
    toy = importlib.import_module("toy_kernel")
    assert toy.twice(1.5) == 3.0
    assert "toy_kernel.twice" in pc.compiled_here()
    del sys.modules["toy_kernel"]
    toy = importlib.import_module("toy_kernel")
    assert toy.twice(2.5) == 5.0
    assert toy.twice.stats.cache_hits, toy.twice.stats
    assert "toy_kernel.twice" not in pc.compiled_here()
    del sys.modules["toy_kernel"]
