"""A small polydisperse bed for the checkpoint, restart and export tests (shared helper, not a test module).

150 spheres (radii 2.6-3.05 mm, 2650 kg/m^3) on a 5.8 mm lattice, so the larger neighbours start overlapping, with
random velocities, in a box whose +x wall moves inwards: many ball-ball and ball-wall contacts with friction
and rolling history from the first steps, an automatic timestep, a moving wall, and a spatial reorder of
storage and pair list every 100 steps.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

BOX = 0.036  # m


def write_bed_csv(path: Path, seed: int = 7, nx: int = 5, ny: int = 5, nz: int = 6) -> Path:
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), -1).reshape(-1, 3)
    x = 0.0058 * g + 0.0045
    n = len(x)
    r = rng.uniform(0.0026, 0.00305, n)
    v = rng.normal(0.0, 0.02, (n, 3))
    w = rng.normal(0.0, 5.0, (n, 3))
    rows = np.column_stack([np.arange(1, n + 1), x, r, v, w])
    np.savetxt(path, rows, delimiter=",", header="id,x,y,z,radius,vx,vy,vz,wx,wy,wz", comments="",
               fmt=["%d"] + ["%.17g"] * 10)
    return path


def bed_toml(csv: Path, duration: float, extra: str = "") -> str:
    return f"""
[simulation]
duration = {duration!r}
timestep = "auto"
seed = 3

[contact]
model = "rrlinear"
effective_modulus = 1.0e6
stiffness_ratio = 1.5
friction = 0.5
rolling_friction = 0.1
local_damping = 0.1

[neighbor]
skin = 0.0006
reorder_interval = 100    # spatial reorders at steps 0, 100, ...: the restart tests cross them

[output]
progress_interval = 1000.0
{extra}

[[walls]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]

[[walls]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [1.0, 0.0, 0.0]

[[walls]]
type = "rectangle"
corner = [{BOX!r}, 0.0, 0.0]
edge1 = [0.0, {BOX!r}, 0.0]
edge2 = [0.0, 0.0, 0.05]
velocity = [-0.05, 0.0, 0.0]

[[walls]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]

[[walls]]
type = "cylinder"
base_center = [0.018, 0.018, 0.0]
radius = 0.04
height = 0.05

[[particles]]
file = "{csv.name}"
density = 2650.0
"""


def write_bed(folder: Path, duration: float, extra: str = "") -> Path:
    """bed.csv and bed.toml in ``folder``; returns the TOML path."""
    folder.mkdir(parents=True, exist_ok=True)
    csv = write_bed_csv(folder / "bed.csv")
    toml = folder / "bed.toml"
    toml.write_text(bed_toml(csv, duration, extra))
    return toml
