"""Field end-dump scenario (scenarios/field_dump.py): a reduced run and the pieces it is made of.

The reduced run: three dumps of 250 kg of the field curve cut to 150-300 mm (scalped coarse: the 1.5 m slice
is 5 Dmax wide) from a 1.5 m platform over a rough 37 deg face, E* = 1e8 Pa (impact overlap 4% of R), with a
high friction and rolling resistance (0.6, 0.3) so that the little rock it has forms a pile and comes to rest
within seconds.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from pardem.errors import ConfigError
from pardem.simulation import Simulation
from postproc import field as pf
from scenarios import Scenario
from scenarios import field_dump as fd
from scenarios.psd import preset

ROOT = Path(__file__).resolve().parents[1]
PRESET = ROOT / "scenarios" / "field_dump.toml"
CUT = (150.0, 300.0)

SMALL = ["field.dumps=3", "field.dump_mass=250.0", "field.height=1.5", "field.width=1.5",
         "field.platform_length=1.0", "field.runout_length=2.0", "field.bed_length=0.6", "field.release_height=0.2",
         "field.release_velocity=[1.0, 0.0, 0.0]", "field.min_interval=0.8", "field.max_interval=3.0",
         "field.rest_energy=1e-3", "field.rest_time=0.2", "field.face_layer_min_size_mm=220.0",
         "field.bin_width=0.25", "field.base_layer=0.3", "contact.effective_modulus=1e8", "contact.friction=0.6",
         "contact.rolling_friction=0.3", "simulation.duration=12.0", "output.interval=0.5",
         "decomposition.lo=-1.0", "decomposition.hi=4.0"]


def reduced_toml(folder) -> Path:
    """The preset with its PSD replaced by the field curve cut to 150-300 mm (an override cannot unset the
    preset), scalped at 150 mm."""
    c = preset("malartic_field").cut(*CUT)
    text = PRESET.read_text().replace('preset = "malartic_field"', f"sizes_mm = {c.sizes_mm.tolist()}\n"
                                      f"passing_percent = {c.passing.tolist()}")
    text = text.replace("min_size_mm = 100.0", f"min_size_mm = {CUT[0]}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "field_small.toml").write_text(text)
    return folder / "field_small.toml"
