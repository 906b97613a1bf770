"""The command line on inputs that are not there or not what they should be, and ``pardem bench``.

A bad input must end the command with a non-zero status and one line that names the file (or the key) at
fault, never a traceback (the project's rule for bad input). The exact wording is pardem.cli's business; these
tests only require the status, the single line and the name.
"""
from __future__ import annotations

import json

import pytest

from pardem import cli

GOOD = """
[simulation]
duration = 0.01
timestep = 1.0e-5
gravity = [0.0, 0.0, -9.81]

[contact]
effective_modulus = 1.0e7
friction = 0.5
rolling_friction = 0.1

[[walls]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
"""
PARTICLES = """
[[particles]]
file = "{name}"
density = 2500.0
"""


def _one_line(capsys) -> str:
    cap = capsys.readouterr()
    text = (cap.err + cap.out).strip()
    assert text, "no message"
    assert "Traceback" not in text
    assert "\n" not in text, f"more than one line:\n{text}"
    return text


def _run(capsys, path, out, *extra):
    code = cli.main(["run", str(path), "--out", str(out), "--quiet", *extra])
    return code, _one_line(capsys) if code != 0 else capsys.readouterr()


def test_missing_scenario_file(tmp_path, capsys):
    missing = tmp_path / "no_such_scenario.toml"
    code, line = _run(capsys, missing, tmp_path / "out")
    assert code != 0
    assert "no_such_scenario.toml" in line
    assert not (tmp_path / "out" / "snapshots.h5").exists()


@pytest.mark.parametrize("text", ["[simulation\nduration = 1.0\n", "[simulation]\nduration = = 1.0\n",
                                  GOOD + "\n[contact]\nfriction = 0.2\n"],
                         ids=["unclosed table", "bad value", "table twice"])
def test_toml_syntax_error(tmp_path, capsys, text):
    path = tmp_path / "broken.toml"
    path.write_text(text)
    code, line = _run(capsys, path, tmp_path / "out")
    assert code != 0
    assert "broken.toml" in line


@pytest.mark.parametrize("csv, words", [
    ("id,x,y,z\n1,0,0,0.01\n", "radius"),                             # a required column missing
    ("id,x,y,z,radius,colour\n1,0,0,0.01,0.005,3\n", "colour"),       # an unknown column
    ("id,x,y,z,radius\n1,0,0,0.01,abc\n", None),                      # not a number
    ("id,x,y,z,radius\n1,0,0,0.01,0.005\n2,0,0.02,0.01\n", None),     # a short row
    ("id,x,y,z,radius\n1,0,0,0.01,-0.005\n", None),                   # a negative radius
    ("id,x,y,z,radius\n1,0,0,0.01,nan\n", None),                      # not finite
], ids=["missing column", "unknown column", "not a number", "short row", "negative radius", "nan"])
def test_bad_particle_csv(tmp_path, capsys, csv, words):
    (tmp_path / "bed.csv").write_text(csv)
    path = tmp_path / "scenario.toml"
    path.write_text(GOOD + PARTICLES.format(name="bed.csv"))
    code, line = _run(capsys, path, tmp_path / "out")
    assert code != 0
    assert "bed.csv" in line or "particles[0].file" in line
    if words:
        assert words in line


def test_missing_particle_csv(tmp_path, capsys):
    path = tmp_path / "scenario.toml"
    path.write_text(GOOD + PARTICLES.format(name="not_there.csv"))
    code, line = _run(capsys, path, tmp_path / "out")
    assert code != 0
    assert "not_there.csv" in line


def test_the_good_scenario_runs(tmp_path, capsys):
    """The control: the same scenario with a valid CSV runs (so the failures above are the inputs' fault)."""
    (tmp_path / "bed.csv").write_text("id,x,y,z,radius\n1,0,0,0.00499,0.005\n2,0.02,0,0.00499,0.005\n")
    path = tmp_path / "scenario.toml"
    path.write_text(GOOD + PARTICLES.format(name="bed.csv"))
    code, _ = _run(capsys, path, tmp_path / "out")
    assert code == 0
    assert (tmp_path / "out" / "final.h5").is_file()


# -- pardem bench ----------------------------------------------------------------------------------------------
def _column(tmp_path, n=5, r=0.005):
    """n spheres stacked on the floor, each touching the next (overlap 1e-5 m): n - 1 pairs, one wall contact."""
    rows = [f"{k + 1},0,0,{r - 1e-5 + k * (2 * r - 1e-5)},{r}" for k in range(n)]
    (tmp_path / "column.csv").write_text("id,x,y,z,radius\n" + "\n".join(rows) + "\n")
    path = tmp_path / "column.toml"
    path.write_text(GOOD + PARTICLES.format(name="column.csv"))
    return path


def test_bench_prints_one_json_line_with_the_run_figures(tmp_path, capsys):
    path = _column(tmp_path)
    assert cli.main(["bench", str(path), "--steps", "20"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1
    out = json.loads(lines[0])
    assert out["code"] == "pardem" and out["ranks"] == 1
    assert out["particles"] == 5 and out["steps"] == 20
    assert out["timestep"] == 1.0e-5                         # the scenario's fixed step
    assert out["contacts_per_particle"] == pytest.approx(2 * 4 / 5)   # 4 touching pairs in the column
    assert out["seconds"] > 0 and out["particle_steps_per_s"] == pytest.approx(5 * 20 / out["seconds"])
    assert out["rebuilds"] == 0                              # nothing moves half a skin in 20 steps
    assert set(out["timing_max"]) == {"neighbor", "comm", "pair", "wall", "integrate"}
    # memory: the arrays that grow with the particles, per particle, and the peak resident set
    from pardem.simulation import Simulation
    sim = Simulation.from_toml(path)
    sim.step(1)
    s, nl = sim.state, sim.nlist
    rows = sum(getattr(s, f)[0].nbytes for f in ("x", "v", "w", "force", "torque", "radius", "mass", "inertia"))
    pairs = nl.pi.shape[0] * (8 + 8 + 8 + 6 * 8)  # pi, pj, keys, history
    assert out["bytes_per_particle"] == pytest.approx(sim.held_bytes() / 5)
    assert sim.held_bytes() >= 5 * (rows + 3 * 8) + pairs and out["bytes_per_particle"] < 2048
    assert out["peak_rss_MB"] > 10.0


def test_bench_with_an_override_and_a_bad_key(tmp_path, capsys):
    path = _column(tmp_path)
    assert cli.main(["bench", str(path), "--steps", "5", "--set", "simulation.timestep=2e-5"]) == 0
    assert json.loads(capsys.readouterr().out)["timestep"] == 2.0e-5
    assert cli.main(["bench", str(path), "--steps", "5", "--set", "contact.frictoin=0.3"]) != 0
    assert "contact.frictoin" in _one_line(capsys)


def test_bench_on_a_missing_scenario(tmp_path, capsys):
    assert cli.main(["bench", str(tmp_path / "absent.toml"), "--steps", "5"]) != 0
    assert "absent.toml" in _one_line(capsys)


# -- pardem run --parameters FILE:NAME --------------------------------------------------------------------------
CALIBRATION = {"specimens": {"19": {"set": ["contact.friction=0.2100", "contact.rolling_friction=0.2300"]},
                             "89": {"set": ["contact.friction=0.1000", "contact.rolling_friction=0.1000"]},
                             "25": {"mu": None, "mu_r": None}},
               "extrapolated": {"89": {"set": ["contact.friction=0.2600", "contact.rolling_friction=0.1400"]},
                                "1000": {"set": ["contact.friction=0.3800", "contact.rolling_friction=0.0100"]},
                                "2": {"mu": 0.31, "mu_r": -0.0213, "clipped_to_zero": ["mu_r"],
                                      "set": ["contact.friction=0.3100", "contact.rolling_friction=0.0000"]}}}


def _parameter_run(tmp_path, capsys, spec, *extra):
    (tmp_path / "bed.csv").write_text("id,x,y,z,radius\n1,0,0,0.00499,0.005\n2,0.02,0,0.00499,0.005\n")
    path = tmp_path / "scenario.toml"
    path.write_text(GOOD + PARTICLES.format(name="bed.csv"))
    (tmp_path / "calibration.json").write_text(json.dumps(CALIBRATION))
    out = tmp_path / "out"
    code, msg = _run(capsys, path, out, "--parameters", spec.replace("CAL", str(tmp_path / "calibration.json")), *extra)
    contact = json.loads((out / "config.json").read_text())["contact"] if code == 0 else None
    return code, msg, contact


@pytest.mark.parametrize("name,mu,mu_r", [("1000", 0.38, 0.01), ("specimens.19", 0.21, 0.23), ("19", 0.21, 0.23),
                                          ("extrapolated.89", 0.26, 0.14), ("specimens.89", 0.1, 0.1)])
def test_parameters_take_the_calibrated_values(tmp_path, capsys, name, mu, mu_r):
    code, _, contact = _parameter_run(tmp_path, capsys, f"CAL:{name}")
    assert code == 0
    assert (contact["friction"], contact["rolling_friction"]) == (mu, mu_r)


def test_an_explicit_set_wins_over_the_parameters(tmp_path, capsys):
    code, _, contact = _parameter_run(tmp_path, capsys, "CAL:1000", "--set", "contact.rolling_friction=0.05")
    assert code == 0
    assert (contact["friction"], contact["rolling_friction"]) == (0.38, 0.05)


def test_a_value_clipped_to_zero_is_said(tmp_path, capsys):
    """A trend below 0 runs with 0, and the run says which value and what the trend gave."""
    code, msg, contact = _parameter_run(tmp_path, capsys, "CAL:2")
    assert code == 0
    assert (contact["friction"], contact["rolling_friction"]) == (0.31, 0.0)
    said = msg.out + msg.err
    assert "--parameters" in said and "mu_r = -0.0213" in said and "below 0" in said, said
    (tmp_path / "b").mkdir()
    code, msg, _ = _parameter_run(tmp_path / "b", capsys, "CAL:1000")
    assert code == 0 and "below 0" not in msg.out + msg.err


@pytest.mark.parametrize("spec,words", [("CAL", "FILE:NAME"), ("CAL:2000", "'2000' is not in"),
                                        ("CAL:89", "both"), ("CAL:25", "no calibrated values"),
                                        ("missing.json:89", "does not exist"), ("CAL:extrapolated.19", "not in")])
def test_bad_parameters_name_the_option(tmp_path, capsys, spec, words):
    code, msg, _ = _parameter_run(tmp_path, capsys, spec)
    assert code == 2
    assert "--parameters" in msg and words in msg, msg
    assert not (tmp_path / "out").exists()  # nothing written for a bad input


def test_parameters_from_a_file_that_is_not_a_calibration(tmp_path, capsys):
    (tmp_path / "other.json").write_text('{"a": 1}')
    code, msg, _ = _parameter_run(tmp_path, capsys, f"{tmp_path / 'other.json'}:89")
    assert code == 2 and "--parameters" in msg and "not a calibration.json" in msg
    (tmp_path / "broken.json").write_text('{"a": ')
    code, msg, _ = _parameter_run(tmp_path, capsys, f"{tmp_path / 'broken.json'}:89")
    assert code == 2 and "--parameters" in msg and "not a calibration file" in msg


def test_the_committed_calibration_feeds_a_run():
    """docs/calibration/calibration.json, the full-size sweep's report (docs/calibration.md), gives every
    specimen's and extrapolated Dmax's --set lines, the values of its own entries to 4 decimals, in range."""
    from pathlib import Path

    from scenarios.calibration.parameters import calibrated_sets
    path = Path(__file__).resolve().parents[1] / "docs" / "calibration" / "calibration.json"
    data = json.loads(path.read_text())
    for group, names in (("specimens", ("19", "25", "38")), ("extrapolated", ("89", "1000"))):
        for name in names:
            e = data[group][name]
            sets = calibrated_sets(f"{path}:{group}.{name}")
            assert sets == [f"contact.friction={e['mu']:.4f}", f"contact.rolling_friction={e['mu_r']:.4f}"]
            assert 0.0 < e["mu"] < 1.0 and 0.0 < e["mu_r"] < 1.0 and not e.get("clipped_to_zero")
