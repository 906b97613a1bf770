"""Bad periodic boundaries on the command line: status 2 and one line naming the key and the reason, nothing
written (tests/test_cli_errors.py's check, on the sample scenario with a [boundary] section appended)."""
from __future__ import annotations

import numpy as np
import pytest

from test_cli_errors import _edited, _pardem, check_one_line, run_bad_cases

PERIODIC_X = '\n[boundary]\nx = "periodic"\nx_lo = -0.5\nx_hi = 0.5\n'

CASES = [
    # (id, old text, new text, appended text, key named, words of the reason)
    ("period below 2 (D_max + skin)", "", "", '\n[boundary]\nx = "periodic"\nx_lo = -0.01\nx_hi = 0.01\n',
     "boundary.x_hi", ["the period x_hi - x_lo = 0.02 m", "shorter than 2 (D_max + skin) = 0.025 m"]),
    ("periodic axis without bounds", "", "", '\n[boundary]\nx = "periodic"\nx_hi = 0.5\n', "boundary.x_lo",
     ["required", 'boundary.x = "periodic"']),
    ("lo above hi", "", "", '\n[boundary]\ny = "periodic"\ny_lo = 0.5\ny_hi = -0.5\n', "boundary.y_hi",
     ["must be above boundary.y_lo = 0.5", "-0.5"]),
    ("lo equal to hi", "", "", '\n[boundary]\ny = "periodic"\ny_lo = 0.5\ny_hi = 0.5\n', "boundary.y_hi",
     ["must be above boundary.y_lo"]),
    ("particle outside the box", "", "", '\n[boundary]\nx = "periodic"\nx_lo = 0.1\nx_hi = 0.5\n',
     "boundary.x_lo", ["starts outside the periodic box", "x = 0 m is not in [0.1, 0.5)"]),
    ("particle on the upper face", "position = [0.0, 0.0, 0.005]", "position = [0.5, 0.0, 0.005]", PERIODIC_X,
     "boundary.x_hi", ["starts outside the periodic box"]),
    ("plane wall across the periodic axis", "", "", '\n[boundary]\nz = "periodic"\nz_lo = -0.5\nz_hi = 0.5\n',
     "walls[0].normal", ["crosses the periodic axis z", "parallel"]),
    ("cylinder with a periodic axis", "", "",
     PERIODIC_X + '\n[[walls]]\ntype = "cylinder"\nbase_center = [0.0, 0.0, 0.0]\nradius = 0.1\nheight = 0.1\n',
     "walls[1].type", ["walls are not periodic", "cylinder"]),
    ("bounds on an open axis", "", "", PERIODIC_X + "y_lo = 0.0\n", "boundary.y_lo",
     ["applies only to a periodic axis"]),
    ("overlap through a face", "position = [0.0, 0.0, 0.005]", "position = [0.496, 0.0, 0.005]",
     PERIODIC_X + "\n[[particles]]\nradius = 0.005\ndensity = 2500.0\nposition = [-0.496, 0.0, 0.005]\n",
     "particles[0]", ["overlaps particles[1]"]),
    ("unknown boundary kind", "", "", '\n[boundary]\nx = "wrap"\n', "boundary.x", ["must be one of", "'wrap'"]),
    ("slab domain other than the box", "", "", PERIODIC_X + "\n[decomposition]\nlo = -2.0\n", "decomposition.lo",
     ["the slab axis x is periodic", "[-0.5, 0.5] m"]),
    ("outflow along the periodic slab axis", "", "", PERIODIC_X + "\n[decomposition]\ndelete_outflow = true\n",
     "decomposition.delete_outflow", ["nothing flows out"]),
]


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    return run_bad_cases(tmp_path_factory, CASES)


@pytest.mark.parametrize("name,key,words", [(c[0], c[4], c[5]) for c in CASES], ids=[c[0] for c in CASES])
def test_bad_boundary_gives_one_line_and_status_2(bad_runs, name, key, words):
    check_one_line(*bad_runs[name], key, words)


def test_periodic_sample_runs(tmp_path):
    """The sample ball, launched along x in a box periodic in x and y: it runs, and ends inside the box."""
    import postproc

    path = _edited(tmp_path, "duration = 1.5", "duration = 0.2",
                   '\n[boundary]\nx = "periodic"\nx_lo = -0.1\nx_hi = 0.1\ny = "periodic"\ny_lo = -0.1\ny_hi = 0.1\n')
    r = _pardem(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"], tmp_path)
    assert r.returncode == 0, r.stderr
    x = postproc.open_run(tmp_path / "out")["position"].sel(xyz="x").isel(particle=0).values
    assert x.min() >= -0.1 and x.max() < 0.1 and x[-1] < x[0]  # it went out through x_hi and came back in


def test_the_resting_scheme_runs_with_periodic_axes(tmp_path):
    """[resting] enabled with a periodic x and y (refused before the scheme measured pairs through the faces):
    the sample ball runs out through x_hi and comes back in."""
    import postproc

    path = _edited(tmp_path, "", "",
                   '\n[boundary]\nx = "periodic"\nx_lo = -0.1\nx_hi = 0.1\ny = "periodic"\ny_lo = -0.1\n'
                   'y_hi = 0.1\n\n[resting]\nenabled = true\n')
    r = _pardem(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"], tmp_path)
    assert r.returncode == 0, r.stderr
    x = postproc.open_run(tmp_path / "out")["position"].sel(xyz="x").isel(particle=0).values
    assert x.min() >= -0.1 and x.max() < 0.1 and np.any(np.diff(x) < -0.1)
