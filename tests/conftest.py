"""Shared test helpers."""
from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_BENCH = ROOT.parent / "shared" / "bench"


@pytest.fixture
def base_config():
    """A minimal valid scenario dict (rrlinear, no damping, a floor) that tests adapt."""
    return {
        "simulation": {"duration": 0.1, "gravity": [0.0, 0.0, -9.81]},
        "contact": {"model": "rrlinear", "effective_modulus": 1.0e7, "stiffness_ratio": 1.0, "friction": 0.5,
                    "rolling_friction": 0.1, "local_damping": 0.0},
        "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}],
        "particles": [],
    }
