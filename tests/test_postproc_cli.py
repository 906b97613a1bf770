"""`pardem post` on a plain (non-scenario) run: --grid and --time, the files it writes, and its one-line errors."""
from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from pardem import cli


@pytest.fixture(scope="module")
def plain_run(tmp_path_factory):
    """Two rows of resting spheres on a floor: 10 mm ones at x < 0.1 m, 30 mm ones at x > 0.1 m (0.05 s)."""
    tmp = tmp_path_factory.mktemp("plain")
    parts = []
    for i in range(6):
        parts.append((0.012 * i, 0.005))
        parts.append((0.12 + 0.032 * i, 0.015))
    lines = ["[simulation]", "duration = 0.05", "gravity = [0.0, 0.0, -9.81]", "[contact]", 'model = "linear"',
             "effective_modulus = 1.0e7", "stiffness_ratio = 1.0", "friction = 0.5", "local_damping = 0.7",
             "[output]", "interval = 0.01", "[[walls]]", 'type = "plane"', "point = [0.0, 0.0, 0.0]",
             "normal = [0.0, 0.0, 1.0]"]
    for x, r in parts:
        lines += ["[[particles]]", f"radius = {r}", "density = 2760.0", f"position = [{x}, 0.0, {r}]"]
    (tmp / "rows.toml").write_text("\n".join(lines) + "\n")
    out = tmp / "run"
    assert cli.main(["run", str(tmp / "rows.toml"), "--out", str(out), "--quiet"]) == 0
    return out


def test_post_with_a_grid_and_a_time(plain_run, capsys):
    assert cli.main(["post", str(plain_run), "--grid", "x=-0.01:0.31:0.1,z=0:0.04:0.04,min_mass=0",
                     "--time", "0.02"]) == 0
    line = capsys.readouterr().out
    assert "post_t0.02.nc" in line and "figures_t0.02/d50_field.png" in line
    with xr.open_dataset(plain_run / "post_t0.02.nc") as nc:
        assert nc.attrs["time_s"] == pytest.approx(0.02, abs=1e-3)   # the nearest snapshot
        assert nc.attrs["Conventions"] == "CF-1.10" and nc.attrs["scenario_kind"] == "generic"
        d50 = nc["D50_mm_field"].values[:, 0]
        # the first cell holds 10 mm spheres only, the second and third 30 mm ones: sieve-curve D50s
        assert d50[0] == pytest.approx(math.sqrt(9.5 * 11.2)) and d50[1] == pytest.approx(math.sqrt(26.5 * 31.5))
        m = 2760 * math.pi / 6 * np.array([0.010, 0.030]) ** 3
        assert float(nc["mass_kg"].sel(section="all")) == pytest.approx(6 * m.sum())
    for name in ("psd.png", "d50_field.png", "d30_field.png", "cut.png"):
        assert (plain_run / "figures_t0.02" / name).stat().st_size > 10_000


def test_post_at_another_time_never_overwrites(plain_run, capsys):
    """The final state's post.nc and figures/, and each --time T's post_t<T>.nc and figures_t<T>/, are
    separate; a folder drawn again holds the figures of that post-processing only."""
    run = plain_run.parent / "times"
    import shutil
    shutil.copytree(plain_run, run)
    for old in list(run.glob("post*.nc")) + list(run.glob("figures*")):
        shutil.rmtree(old) if old.is_dir() else old.unlink()
    grid = ["--grid", "x=-0.01:0.31:0.1,z=0:0.04:0.04,min_mass=0"]
    assert cli.main(["post", str(run)] + grid) == 0
    assert cli.main(["post", str(run), "--time", "0.01"]) == 0
    assert cli.main(["post", str(run), "--time", "0.03"] + grid) == 0
    capsys.readouterr()
    assert sorted(p.name for p in run.glob("post*.nc")) == ["post.nc", "post_t0.01.nc", "post_t0.03.nc"]
    times = {}
    for name in ("post.nc", "post_t0.01.nc", "post_t0.03.nc"):
        with xr.open_dataset(run / name) as nc:
            times[name] = float(nc.attrs["time_s"])
    assert times == pytest.approx({"post.nc": 0.05, "post_t0.01.nc": 0.01, "post_t0.03.nc": 0.03}, abs=1e-3)
    assert sorted(p.name for p in (run / "figures").glob("*.png")) == ["cut.png", "d30_field.png",
                                                                      "d50_field.png", "psd.png"]
    assert sorted(p.name for p in (run / "figures_t0.01").glob("*.png")) == ["psd.png"]  # no grid there
    # the final state again without a grid: its folder keeps no field maps of the earlier --grid
    assert cli.main(["post", str(run)]) == 0
    assert sorted(p.name for p in (run / "figures").glob("*.png")) == ["psd.png"]


def test_post_names_of_two_times_never_coincide():
    """Each time its own files: in the shortest form of T that reads back as T, so times that six digits
    would print alike (0.0100001 and 0.01) get their own."""
    from postproc.post import output_names
    assert output_names(None) == ("post.nc", "figures")
    assert output_names(0.02) == ("post_t0.02.nc", "figures_t0.02") and output_names(3.0)[0] == "post_t3.nc"
    names = {output_names(t) for t in (0.01, 0.0100001, 0.010000100000000001, 1e-07, 1.0000001e-07)}
    assert len(names) == 5 and ("post_t0.0100001.nc", "figures_t0.0100001") in names


def test_post_at_a_time_of_a_drop_folder_is_refused(tmp_path, capsys):
    """A drop-test folder's post.nc holds the rebounds of all its runs, which have no time: --time there is
    one line, and nothing is written (no post_t<T>.nc of all the runs beside the final post.nc)."""
    (tmp_path / "config.json").write_text('{"scenario": {"kind": "drop"}}')
    (tmp_path / "results.json").write_text('{"runs": [{"local_damping": 0.1, "drop_height_m": 1.0, '
                                           '"rebound_height_m": 0.5, "rebound_ratio": 0.5, "expected_ratio": 0.5}], '
                                           '"lab_rebound_range_m": [0.4, 0.6]}')
    assert cli.main(["post", str(tmp_path), "--time", "0.5"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pardem: error: post: --time 0.5: a drop-test folder") and "\n" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config.json", "results.json"]


@pytest.mark.parametrize("args, words", [
    (["--grid", "x=0:1"], "post: --grid: grid 'x=0:1': give at least one axis with a step"),
    (["--grid", "along=0:1:0.1"], "unknown axis 'along' (known here: x, y, z)"),
    (["--time", "9.0"], "post: --time 9: outside the snapshots' times (0 to 0.05"),
])
def test_bad_post_options_are_one_line(plain_run, capsys, args, words):
    assert cli.main(["post", str(plain_run)] + args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pardem: error: post:") and words in err and "\n" not in err, err


def test_post_on_a_folder_without_a_run(tmp_path, capsys):
    assert cli.main(["post", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "no snapshots" in err and "\n" not in err


def test_the_side_view_draws_the_nearest_particles_last(tmp_path):
    """side.png (Figure 12) paints from the farthest particle to the nearest, so the nearest hides the rest."""
    from postproc import figures
    assert figures.far_to_near([1.0, 3.0, 2.0, 3.0]).tolist() == [1, 3, 2, 0]
    path = figures.pile_side([0.0, 0.1, 0.2], [0.05, 0.05, 0.05], [0.0, 0.5, -0.5], [20.0, 40.0, 60.0],
                             tmp_path / "side.png", "three spheres")
    assert path.stat().st_size > 5_000


def test_a_series_that_cannot_be_read_is_one_line(plain_run, tmp_path, capsys):
    """A truncated snapshots.h5 (a damaged copy, or a read that meets a snapshot being written): one line that
    names the folder and HDF5's reason, exit 2."""
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "config.json").write_bytes((plain_run / "config.json").read_bytes())
    (bad / "snapshots.h5").write_bytes((plain_run / "snapshots.h5").read_bytes()[:5000])
    assert cli.main(["post", str(bad), "--time", "0.02"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"pardem: error: post: {bad}: the particles cannot be read (") and "\n" not in err, err
