"""The field end-dump scenario's reduced run, shared by the field tests (shared helper, not a test module).

SMALL: three dumps of 250 kg from a 1.5 m platform into a 1.5 m slice (tests/test_scenario_field.py says what
the run is); reduced_toml writes the preset with its PSD cut to 150-300 mm and side walls.
tests/test_scenario_field.py runs it, tests/test_scenario_field_setup.py builds it, tests/mpi/test_field_ranks.py
runs two of its dumps on 2 ranks.
"""
from __future__ import annotations

from pathlib import Path

from scenarios.psd import preset

ROOT = Path(__file__).resolve().parents[1]
PRESET = ROOT / "scenarios" / "field_dump.toml"
CUT = (150.0, 300.0)

#: the longest interval between dumps of the reduced run (s). When the dumps of this 93-sphere run come to rest
#: follows the round-off of its force sums: 2.4 to 3.8 s after their start with the spatial reorder every 100 or
#: 1000 steps, so that a bound of 3 s cut some and not others; 6 s leaves each the time to come to rest
MAX_INTERVAL = 6.0
SMALL = ["field.dumps=3", "field.dump_mass=250.0", "field.height=1.5", "field.width=1.5",
         "field.platform_length=1.0", "field.runout_length=2.0", "field.bed_length=0.6", "field.release_height=0.2",
         "field.release_velocity=[1.0, 0.0, 0.0]", "field.min_interval=0.8", f"field.max_interval={MAX_INTERVAL}",
         "field.rest_energy=1e-3", "field.rest_time=0.2", "field.face_layer_min_size_mm=220.0",
         "field.bin_width=0.25", "contact.effective_modulus=2e8", "contact.friction=0.6",
         "contact.rolling_friction=0.3", "simulation.duration=20.0", "output.interval=0.5",
         "field.release_batches=2", "field.release_time=0.4"]


def reduced_toml(folder) -> Path:
    """The preset with its PSD replaced by the field curve cut to 150-300 mm (an override cannot unset the
    preset), scalped at 150 mm."""
    c = preset("malartic_field").cut(*CUT)
    text = PRESET.read_text().replace('preset = "malartic_field"', f"sizes_mm = {c.sizes_mm.tolist()}\n"
                                      f"passing_percent = {c.passing.tolist()}")
    text = text.replace("min_size_mm = 100.0", f"min_size_mm = {CUT[0]}")
    # the reduced run keeps the slice between two side walls it was written for (the options' tests set theirs)
    text = text.replace('sides = "periodic"', 'sides = "walls"')
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "field_small.toml").write_text(text)
    return folder / "field_small.toml"
