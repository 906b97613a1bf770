"""The domain bounds of [decomposition] (lo, hi along axis) hold on one rank as on several: a particle leaving
them stops the run with one line naming it, the rank and the step, or, with delete_outflow, is deleted and
counted (tests/mpi/test_edge_cases.py runs the same case on 2 ranks against this serial run)."""
from __future__ import annotations

import json

import pytest

from pardem import cli
from pardem import config as cfgmod
from pardem.errors import SimulationError
from pardem.simulation import Simulation


def _raw(delete: bool, x_thrown: float = 0.45, lo: float = -0.5, hi: float = 0.5):
    parts = [{"radius": 0.005, "density": 2500.0, "position": [-0.2, 0.0, 0.005 + 0.0101 * k]} for k in range(3)]
    parts.append({"radius": 0.005, "density": 2500.0, "position": [x_thrown, 0.0, 0.2], "velocity": [5.0, 0.0, 0.0]})
    return {"simulation": {"duration": 0.03, "gravity": [0.0, 0.0, -9.81]},
            "contact": {"model": "linear", "effective_modulus": 1.0e7, "friction": 0.5, "local_damping": 0.2},
            "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}],
            "particles": parts, "neighbor": {"skin": 0.002},
            "decomposition": {"lo": lo, "hi": hi, "delete_outflow": delete}}


def test_outflow_is_deleted_and_counted_on_one_rank():
    sim = Simulation(cfgmod.validate(_raw(True)))
    m0 = sim.total_mass()
    sim.run_to(0.03)
    assert sim.n_particles == 3 and 4 not in set(sim.state.gid[: sim.state.n_local].tolist())
    assert sim.total_mass() == pytest.approx(0.75 * m0, rel=1e-12)
    assert sim.domain.outflow_deleted == 1
    assert "outflow deleted 1" in sim.domain.log_extra()


def test_outflow_without_deletion_stops_naming_the_particle():
    sim = Simulation(cfgmod.validate(_raw(False)))
    with pytest.raises(SimulationError, match=r"particle 4 left the domain on rank 0 at step \d+: x = 0\.5\d* m "
                                              r"is outside decomposition.lo/hi = \[-0\.5, 0\.5\] m"):
        sim.run_to(0.03)


def test_a_particle_outside_at_the_start_is_refused():
    with pytest.raises(SimulationError, match="particle 4 left the domain on rank 0 at step 0"):
        Simulation(cfgmod.validate(_raw(False, x_thrown=0.6)))


def test_cli_outflow_error_is_one_line(tmp_path, capsys):
    toml = tmp_path / "thrown.toml"
    toml.write_text(_toml(_raw(False)))
    assert cli.main(["run", str(toml), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pardem: error: particle 4 left the domain") and "\n" not in err


def _toml(raw) -> str:
    """The scenario dict as TOML (its values written as JSON, which TOML reads the same: numbers, strings,
    booleans, lists)."""
    lines = []
    for sec in ("simulation", "contact", "neighbor", "decomposition"):
        lines.append(f"[{sec}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in raw[sec].items()]
    for table in ("walls", "particles"):
        for entry in raw[table]:
            lines.append(f"[[{table}]]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in entry.items()]
    return "\n".join(lines) + "\n"
