"""bench/checkouts_compare.py: the medians and ratios of interleaved ``pardem bench`` runs in several checkouts,
computed by hand here, and each checkout described by its commit and uncommitted changes (a real git repo)."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import checkouts_compare as cc  # noqa: E402
import compare  # noqa: E402


def _run(rate, pair_s, steps=100):
    return {"particle_steps_per_s": rate, "steps": steps, "contacts_per_particle": 4.4,
            "timing_max": {"pair": pair_s}}


def test_medians_and_ratios_to_the_first_checkout():
    runs = {"64": [_run(5e6, 0.30), _run(4e6, 0.40), _run(6e6, 0.20)],
            "32": [_run(5.5e6, 0.25), _run(6e6, 0.28), _run(3e6, 0.50)]}
    res = cc.summarise("20k", 100, runs)
    a, b = res["checkouts"]["64"], res["checkouts"]["32"]
    assert (a["particle_steps_per_s"], a["pair_ms_per_step"]) == (5e6, pytest.approx(3.0))
    assert (b["particle_steps_per_s"], b["pair_ms_per_step"]) == (5.5e6, pytest.approx(2.8))
    assert a["rate_ratio"] == 1.0 and b["rate_ratio"] == pytest.approx(1.1)
    assert b["pair_ratio"] == pytest.approx(2.8 / 3.0)
    res["described"] = {"64": {"commit": "abc1234", "changes": []},
                        "32": {"commit": "abc1234", "changes": ["-CHUNK = 64", "+CHUNK = 32"]}}
    res["utc"], res["load_average"] = "2026-12-24 19:30", 2.0
    table = cc.markdown([res]).splitlines()
    assert table[2] == "| 20k | 64 (abc1234) | none | 3 | 5.00 M | 3.00 | 1.000 | 1.000 | 2026-12-24 19:30, 2.0 |"
    assert table[3].startswith("| 20k | 32 (abc1234) | `-CHUNK = 64`; `+CHUNK = 32` | 3 | 5.50 M | 2.80 | 1.100 | "
                               "0.933 |")


def test_a_checkout_is_described_by_its_commit_and_changed_lines(tmp_path):
    def git(*args):
        return subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True, text=True)
    git("init", "-q")
    (tmp_path / "loop.py").write_text("CHUNK = 64\nROWS = 40\n")
    git("add", "loop.py")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "loop")
    (tmp_path / "loop.py").write_text("CHUNK = 32\nROWS = 40\n")
    d = cc.describe(tmp_path)
    assert d["commit"] == git("rev-parse", "--short", "HEAD").stdout.strip()
    assert d["changes"] == ["-CHUNK = 64", "+CHUNK = 32"]


def test_bad_checkouts_get_one_line(tmp_path):
    script = str(ROOT / "bench" / "checkouts_compare.py")
    for args, message in ((["--checkout", "64"], "--checkout: '64': expected LABEL=DIR, DIR a checkout of pardem"),
                          (["--checkout", f"64={tmp_path}"], f"--checkout: '64={tmp_path}': expected LABEL=DIR"),
                          (["--checkout", f"64={ROOT}"], "--checkout: at least two are needed")):
        p = subprocess.run([sys.executable, script, "20k", *args], capture_output=True, text=True)
        assert p.returncode == 2
        assert len(p.stderr.strip().splitlines()) == 1 and p.stderr.startswith(f"pardem: {message}"), p.stderr


def test_a_stamped_row_is_appended_whole(tmp_path):
    row = compare.stamped({"bed": "20k"})
    assert set(row) == {"bed", "utc", "commit", "load_average"} and len(row["utc"]) == len("2026-12-24 19:30")
    path = tmp_path / "rows.json"
    compare.append(path, row)
    compare.append(path, {"bed": "100k"})
    assert json.loads(path.read_text()) == [row, {"bed": "100k"}] and not path.with_suffix(".tmp").exists()
