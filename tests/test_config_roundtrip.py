"""The resolved scenario a run writes (config.json: every key, defaults filled in) is itself a valid scenario
and builds the same simulation."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import pardem
from pardem import config

SAMPLE = Path(__file__).resolve().parent / "data" / "launch.toml"


def test_resolved_scenario_reads_back():
    sim = pardem.Simulation.from_toml(SAMPLE)
    resolved = json.loads(json.dumps(sim.cfg))  # what output.write_config stores
    again = pardem.Simulation.from_dict(resolved)
    assert again.cfg == sim.cfg
    assert again.dt == sim.dt
    np.testing.assert_array_equal(again.walls.cp, sim.walls.cp)
    assert config.validate(resolved) == sim.cfg
