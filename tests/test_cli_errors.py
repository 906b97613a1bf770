"""The command line: bad input ends with status 2 and one line naming the key and the reason (no traceback);
the issue's sample scenario (tests/data/launch.toml) runs as is and its output reads back with postproc.

Each case edits one thing in the sample TOML text and runs ``python -m pardem run FILE --out DIR`` in a fresh
process, with this checkout first on PYTHONPATH.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "tests" / "data" / "launch.toml"


def _pardem(args, cwd):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "pardem", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)


def _edited(tmp_path, old, new, extra=""):
    text = SAMPLE.read_text()
    if old:
        assert old in text
        text = text.replace(old, new, 1)
    path = tmp_path / "case.toml"
    path.write_text(text + extra)
    return path


CASES = [
    # (id, old text, new text, appended text, key named, words of the reason)
    ("misspelled key", "friction = 0.5", "frition = 0.5", "", "contact.frition", ["unknown key"]),
    ("unknown section key", "duration = 1.5", "duration = 1.5\nend_time = 2.0", "", "simulation.end_time",
     ["unknown key"]),
    ("wrong type", "friction = 0.5", 'friction = "high"', "", "contact.friction", ["expected a number", "'high'"]),
    ("vector of 2", "gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, -9.81]", "", "simulation.gravity",
     ["list of 3 numbers"]),
    ("negative radius", "radius = 0.005", "radius = -0.005", "", "particles[0].radius", ["> 0", "-0.005"]),
    ("local damping 1", "local_damping = 0.0", "local_damping = 1.0", "", "contact.local_damping", ["< 1"]),
    ("local damping < 0", "local_damping = 0.0", "local_damping = -0.1", "", "contact.local_damping", [">= 0"]),
    ("modulus zero", "effective_modulus = 1.0e7", "effective_modulus = 0.0", "", "contact.effective_modulus",
     ["> 0"]),
    ("modulus negative", "effective_modulus = 1.0e7", "effective_modulus = -1.0e7", "",
     "contact.effective_modulus", ["> 0"]),
    ("overlapping particles", "", "",
     "[[particles]]\nradius = 0.005\ndensity = 2500.0\nposition = [0.008, 0.0, 0.005]\n", "particles[0]",
     ["overlaps particles[1]"]),
    ("timestep above critical", "duration = 1.5", "duration = 1.5\ntimestep = 1.0e-3", "", "simulation.timestep",
     ["above the critical step", "allow_unstable_timestep"]),
]


def run_bad_cases(tmp_path_factory, cases) -> dict:
    """Run every case (rows as in CASES) at once, a few processes in parallel (each start-up costs ~1 s of
    imports); {case id: (its folder, the completed process)}."""
    from concurrent.futures import ThreadPoolExecutor

    # the folders are made here, in this thread: tmp_path_factory is not thread-safe
    dirs = [tmp_path_factory.mktemp(c[0].replace(" ", "_")) for c in cases]

    def one(args):
        d, case = args
        path = _edited(d, *case[1:4])
        return d, _pardem(["run", str(path), "--out", str(d / "out"), "--quiet"], d)

    with ThreadPoolExecutor(max_workers=4) as pool:
        return dict(zip([c[0] for c in cases], pool.map(one, zip(dirs, cases))))


def check_one_line(tmp_path, r, key, words) -> None:
    """Status 2, one line on stderr that names ``key`` and holds ``words``, no traceback, nothing written."""
    assert r.returncode == 2, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    line = lines[0]
    assert line.startswith(f"pardem: error: {key}: "), line
    for w in words:
        assert w in line, line
    assert not (tmp_path / "out").exists()  # nothing written before the input is known good


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    return run_bad_cases(tmp_path_factory, CASES)


@pytest.mark.parametrize("name,key,words", [(c[0], c[4], c[5]) for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_gives_one_line_and_status_2(bad_runs, name, key, words):
    check_one_line(*bad_runs[name], key, words)


def test_override_with_a_misspelled_key(tmp_path):
    r = _pardem(["run", str(SAMPLE), "--out", str(tmp_path / "out"), "--set", "contact.rolling_fricton=0.2"],
                tmp_path)
    assert r.returncode == 2
    assert r.stderr.splitlines() == ["pardem: error: contact.rolling_fricton: unknown key (did you mean 'rolling_friction'?)"]


def test_unstable_timestep_accepted_when_allowed(tmp_path):
    path = _edited(tmp_path, "duration = 1.5", "duration = 0.01\ntimestep = 1.0e-4\nallow_unstable_timestep = true")
    r = _pardem(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out" / "final.h5").is_file()


@pytest.mark.slow  # the stop distance: tests/test_rolling_analytic.py; the sample by the CLI: test_quiet_...
def test_issue_sample_runs_and_reads_back(tmp_path):
    """The issue's TOML as is. Its ball starts at zero overlap, so it bounces on the normal spring (Fn between 0
    and 2 m g, mean m g) while it slides and rolls; the stop distance still matches Ai et al. to ~5e-5, checked
    here to 1e-3."""
    import postproc

    out = tmp_path / "run"
    r = _pardem(["run", str(SAMPLE), "--out", str(out), "--quiet"], tmp_path)
    assert r.returncode == 0, r.stderr
    ds = postproc.open_run(out)
    assert set(ds["position"].dims) == {"time", "particle", "xyz"}
    assert ds["position"].dims == ("time", "particle", "xyz")
    assert ds.sizes["particle"] == 1 and ds.sizes["xyz"] == 3
    assert ds.sizes["time"] == 151  # t = 0, 0.01, ..., 1.5
    np.testing.assert_allclose(ds["time"].values, np.arange(151) * 0.01, atol=1e-4)  # within a step
    for v, unit in (("position", "m"), ("velocity", "m/s"), ("angular_velocity", "rad/s"), ("radius", "m"),
                    ("mass", "kg")):
        assert ds[v].attrs["units"] == unit
    assert ds["time"].attrs["units"] == "s"
    mu, mu_r, v0, g = 0.5, 0.1, 1.0, 9.81
    t1 = 2 * v0 / (g * (7 * mu - 5 * mu_r))
    v1 = 5 * v0 * (mu - mu_r) / (7 * mu - 5 * mu_r)
    x_stop = v0 * t1 - 0.5 * mu * g * t1**2 + v1**2 / (2 * 5 / 7 * mu_r * g)  # 0.37377 m at t = 1.019 s
    x = ds["position"].sel(xyz="x").isel(particle=0).values
    assert x[-1] == pytest.approx(x_stop, rel=1e-3)
    assert np.ptp(x[ds["time"].values > 1.1]) < 1e-6  # at rest after the stop
    assert math.isclose(float(ds["radius"].values[0]), 0.005)


def test_misspelling_gets_a_hint():
    from pardem.config import ConfigError, validate
    import pytest
    for wrong, right in (("frition", "friction"), ("rolling_fricton", "rolling_friction")):
        raw = {"simulation": {"duration": 1.0}, "contact": {"effective_modulus": 1e6, wrong: 0.3}}
        with pytest.raises(ConfigError, match=f"did you mean '{right}'"):
            validate(raw)


def test_a_scenario_kinds_section_needs_that_kind():
    from pardem.config import ConfigError, validate
    import pytest
    raw = {"simulation": {"duration": 1.0}, "contact": {"effective_modulus": 1e6}, "repose": {}}
    with pytest.raises(ConfigError, match="repose: section belongs to scenario kind 'repose', not 'generic'"):
        validate(raw)


def test_quiet_leaves_the_closing_summary_only(tmp_path):
    r = _pardem(["run", str(SAMPLE), "--out", str(tmp_path / "out"), "--quiet", "--set", "simulation.duration=0.05"],
                tmp_path)
    assert r.returncode == 0 and r.stderr == ""
    (line,) = r.stdout.splitlines()
    assert line.startswith("pardem: 1 particles,") and line.endswith(f"output in {tmp_path / 'out'}")


def test_messages_go_through_logging_with_a_rank_filter(capsys):
    """Rank 0 prints; another rank prints only what is marked for every rank; --quiet keeps results and
    warnings; INFO goes to stdout, WARNING to stderr."""
    import logging
    from pardem import log
    try:
        log.configure(rank=1)
        log.info("pardem: on every rank alike")
        logging.getLogger("pardem").error("pardem: only here", extra={"all_ranks": True})
        assert capsys.readouterr() == ("", "pardem: only here\n")
        log.configure(quiet=True, rank=0)
        log.info("pardem: detail")
        log.result("pardem: summary")
        log.warning("pardem: look")
        assert capsys.readouterr() == ("pardem: summary\n", "pardem: look\n")
    finally:
        log.configure()
