"""The repose test's compacted fill: ``repose.fill_friction`` and ``repose.fill_rolling_friction``.

- :func:`scenarios.repose.fill_contact` sets mu and mu_r in the ball-ball row and in every wall's row, and only
  the columns whose key is given;
- a tiny run with both at 0: while the fill settles no contact carries a tangential force or a rolling moment,
  so no sphere, placed without spin, turns: in the checkpoint of the fill every angular velocity is round-off
  (the moment l n x (f_n n) of a normal force is zero but for the rounding of its cross product, under
  1e-9 rad/s), where the run's own friction turns the spheres at more than 1e-3 rad/s;
- that run stopped during the fill and extended through the lift ends bit for bit as the straight run, and
  from the lift on every contact row is the scenario's own again (the checkpoint of the fill keeps the fill's
  wall rows);
- a negative value is refused with one line.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pardem import checkpoint, cli
from pardem.build import build_walls, contact_params
from pardem.contact_law import CP_MU, CP_MUR
from pardem.errors import EXIT_CHECKS
from scenarios.base import load
from scenarios.repose import fill_contact
from test_repose_rest import TINY
from test_scenario_resume import _assert_same_final, _cli, _with_duration

ROOT = Path(__file__).resolve().parents[1]
TOML = ROOT / "scenarios" / "repose_19mm.toml"
FILL = ["repose.fill_friction=0.0", "repose.fill_rolling_friction=0.0"]


def _rows(sets=()):
    cfg, _ = load(TOML, list(sets))
    cp = contact_params(cfg["contact"])
    return cfg, cp, build_walls(cfg["walls"], cp).cp


def test_fill_contact_sets_the_given_columns_only():
    cfg, cp, wcp = _rows(["walls.0.friction=0.5"])
    cp0, wcp0 = cp.copy(), wcp.copy()
    fill_contact(cp, wcp, {"fill_friction": 0.05, "fill_rolling_friction": None})
    assert cp[CP_MU] == 0.05 and np.all(wcp[:, CP_MU] == 0.05)
    others = np.arange(cp.shape[0]) != CP_MU
    assert np.array_equal(cp[others], cp0[others]) and np.array_equal(wcp[:, others], wcp0[:, others])
    fill_contact(cp, wcp, {"fill_friction": None, "fill_rolling_friction": 0.0})
    assert cp[CP_MUR] == 0.0 and np.all(wcp[:, CP_MUR] == 0.0) and cp0[CP_MUR] == 0.225
    _, cp, wcp = _rows(['contact.model="linear"'])  # no rolling resistance: mu_r stays 0
    fill_contact(cp, wcp, {"fill_friction": None, "fill_rolling_friction": 0.3})
    assert cp[CP_MUR] == 0.0 and np.all(wcp[:, CP_MUR] == 0.0)


def _spin(out):
    return checkpoint.load_latest(out)["arrays"]["particles/w"]


@pytest.mark.slow  # three tiny repose runs
def test_a_frictionless_fill_does_not_turn_and_the_lift_restores_the_rock(tmp_path):
    sets = TINY + FILL
    rough = tmp_path / "rough"
    assert _cli(TOML, rough, _with_duration(TINY, 0.2)) == EXIT_CHECKS  # ended in the fill, not at rest
    assert np.abs(_spin(rough)).max() > 1e-3  # the run's own friction turns the spheres

    straight = tmp_path / "straight"
    assert _cli(TOML, straight, _with_duration(sets, 0.6)) == EXIT_CHECKS
    out = tmp_path / "stopped"
    assert _cli(TOML, out, _with_duration(sets, 0.2)) == EXIT_CHECKS
    ck = checkpoint.load_latest(out)
    assert ck["meta"]["schedule"]["stage"] == "fill"
    assert np.abs(ck["arrays"]["particles/w"]).max() < 1e-9  # no moment on any sphere while the fill settled
    assert np.all(ck["arrays"]["walls/cp"][:, [CP_MU, CP_MUR]] == 0.0)

    assert _cli(TOML, out, _with_duration(sets, 0.6)) == EXIT_CHECKS  # on through the lift
    _assert_same_final(straight, out)
    ck = checkpoint.load_latest(out)
    assert ck["meta"]["schedule"]["stage"] in ("lift", "runout")
    _, _, wcp = _rows()
    assert np.array_equal(ck["arrays"]["walls/cp"], wcp)  # the scenario's own rows from the lift on
    assert np.abs(ck["arrays"]["particles/w"]).max() > 1e-3


@pytest.mark.parametrize("key", ["fill_friction", "fill_rolling_friction"])
def test_a_negative_fill_friction_is_one_line(tmp_path, capsys, key):
    assert cli.main(["run", str(TOML), "--out", str(tmp_path), "--set", f"repose.{key}=-0.1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pardem: error:") and f"repose.{key}" in err and "\n" not in err, err
