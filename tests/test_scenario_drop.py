"""Drop test scenario: rebound height against local damping, checked against theory.

The reference is computed here, independently of the scenario's own ``expected_ratio``: the ball's 1-D motion
m z'' = F + F_d, with F the unbalanced force (gravity and the floor's spring kn delta) and PFC's local damping
F_d = -alpha |F'| sign(z') written literally (F' = F in "unbalanced" mode, the contact force alone in "contact"
mode), integrated through the contact by RK4 at 2,000 steps per contact, the flights before and after it in
closed form (constant acceleration).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from pardem import cli
from scenarios import Scenario
from scenarios.drop import expected_ratio

PRESET = Path(__file__).resolve().parents[1] / "scenarios" / "drop_test.toml"
SMALL = ["drop.drop_height=0.1", "drop.local_damping_values=[0.0, 0.4, 0.8]", "simulation.duration=1.0",
         "output.interval=0.5"]


def _rebound_ratio(alpha, mode, kn, m, g=9.81, h=0.1):
    """h_rebound / h of the module docstring's 1-D model (z: height of the ball's lowest point)."""
    def accel(z, v):
        contact = kn * max(-z, 0.0)
        f = contact - m * g                      # unbalanced force, upwards
        base = f if mode == "unbalanced" else contact
        return (f - alpha * abs(base) * np.sign(v)) / m

    a_down = accel(1.0, -1.0)                    # free fall: (1 - alpha) g in PFC mode, g in contact mode
    z, v = 0.0, -math.sqrt(2.0 * -a_down * h)    # at first touch
    dt = math.pi * math.sqrt(m / kn) / 2000.0
    while z <= 0.0:                              # RK4 through the contact
        k1 = (v, accel(z, v))
        k2 = (v + 0.5 * dt * k1[1], accel(z + 0.5 * dt * k1[0], v + 0.5 * dt * k1[1]))
        k3 = (v + 0.5 * dt * k2[1], accel(z + 0.5 * dt * k2[0], v + 0.5 * dt * k2[1]))
        k4 = (v + dt * k3[1], accel(z + dt * k3[0], v + dt * k3[1]))
        z += dt / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        v += dt / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    v_out = v - z / v * accel(z, v)              # back to z = 0 (first order in the last step's overshoot)
    return v_out**2 / (2.0 * -accel(1.0, 1.0)) / h   # rising: (1 + alpha) g in PFC mode


@pytest.mark.parametrize("mode", ["unbalanced", "contact"])
def test_rebound_ratio_follows_local_damping_theory(tmp_path, mode):
    sc = Scenario.from_toml(PRESET, SMALL + [f"contact.damping_mode=\"{mode}\""])
    res = sc.execute(tmp_path, progress=False)
    r, e_star = 0.05, 1.0e6
    m = 4 / 3 * math.pi * r**3 * 2760.0
    kn = math.pi * r * e_star  # ball-wall stiffness, deformability method
    for run in res["runs"]:
        a = run["local_damping"]
        rigid = ((1 - a) / (1 + a)) ** (2 if mode == "unbalanced" else 1)
        reference = _rebound_ratio(a, mode, kn, m)
        # the scenario's own check uses expected_ratio: it must agree with the integrated model (to the
        # RK4 and end-point error, 1e-4) and reduce to the rigid formula
        assert expected_ratio(a, mode, kn, m, 9.81, 0.1) == pytest.approx(reference, rel=1e-4)
        assert expected_ratio(a, mode) == pytest.approx(rigid)
        assert run["apex_reached"]
        ratio = run["rebound_height_m"] / 0.1
        # against the integrated model: 1% (time discretisation of the run, ~100 steps per contact)
        assert ratio == pytest.approx(reference, rel=0.01), run
        # against (1 - a)/(1 + a) (squared in PFC mode) for a <= 0.4: the gravity correction is about
        # delta_max / h = 4% in contact mode and below 0.5% in PFC mode (with the step error)
        if a <= 0.4:
            assert ratio == pytest.approx(rigid, rel=0.06 if mode == "contact" else 0.005), run
    assert all(c["passed"] for c in res["checks"])


def test_cli_writes_results_with_fixed_names(tmp_path, capsys):
    out = tmp_path / "drop"
    assert cli.main(["run", str(PRESET), "--out", str(out), "--quiet", "--set", "drop.drop_height=0.1",
                     "--set", "drop.local_damping_values=[0.4]", "--set", "simulation.duration=1.0"]) == 0
    res = json.loads((out / "results.json").read_text())
    assert set(res["runs"][0]) >= {"local_damping", "drop_height_m", "rebound_height_m"}
    assert res["runs"][0]["local_damping"] == 0.4 and res["particles"] == 1 and res["steps"] > 0
    assert (out / "alpha_0.400" / "final.h5").is_file() and (out / "alpha_0.400" / "snapshots.h5").is_file()
    assert "Drop test:" in capsys.readouterr().out


@pytest.mark.parametrize("setting, words", [("drop.bogus=1", "drop.bogus: unknown key"),
                                            ("drop.local_damping_values=[0.2, 1.0]", "must lie in [0, 1)"),
                                            ("repose.mass=2.0", "belongs to scenario kind")])
def test_bad_keys_are_one_line_errors(tmp_path, capsys, setting, words):
    assert cli.main(["run", str(PRESET), "--out", str(tmp_path), "--set", setting]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pardem: error:") and words in err and "\n" not in err


def test_a_finished_scenario_run_is_measured_again_not_rerun(tmp_path, capsys):
    """The same command on a finished run folder steps nothing: it reads the final checkpoints back and
    reports the same rebounds; --fresh starts over; a physics change is refused, naming the key."""
    out = tmp_path / "drop"
    small = ["--quiet", "--set", "drop.drop_height=0.1", "--set", "drop.local_damping_values=[0.4, 0.8]",
             "--set", "simulation.duration=1.0"]
    assert cli.main(["run", str(PRESET), "--out", str(out)] + small) == 0
    first = json.loads((out / "results.json").read_text())
    stamps = sorted(p.stat().st_mtime_ns for p in out.rglob("checkpoint*.h5"))
    assert len(stamps) == 4 and first["resumed"] == []
    capsys.readouterr()
    assert cli.main(["run", str(PRESET), "--out", str(out)] + small) == 0
    again = json.loads((out / "results.json").read_text())
    assert sorted(p.stat().st_mtime_ns for p in out.rglob("checkpoint*.h5")) == stamps  # untouched
    assert again["runs"] == first["runs"]
    assert [r["complete"] for r in again["resumed"]] == [True, True]
    # the wall time of the run is the first session's (nothing ran since, but the read-back)
    assert again["wall_seconds"] == pytest.approx(first["wall_seconds"], rel=0.5)
    capsys.readouterr()
    assert cli.main(["run", str(PRESET), "--out", str(out), "--set", "contact.effective_modulus=2e6"] + small) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("pardem: error: contact.effective_modulus:") and "--fresh" in err
    assert cli.main(["run", str(PRESET), "--out", str(out), "--fresh"] + small) == 0
    assert json.loads((out / "results.json").read_text())["resumed"] == []
    assert sorted(p.stat().st_mtime_ns for p in out.rglob("checkpoint*.h5")) != stamps
