"""scenarios' entry point into pardem (:mod:`pardem.plugins`): the scenario kinds (``pardem run`` hands a file of
a kind to :func:`scenarios.base.run_file`), the commands ``export``, ``post`` and ``calibrate``, and the reader
of ``pardem run --parameters``. Each command's work is imported only when it runs."""
from __future__ import annotations


def _export_arguments(e) -> None:
    e.add_argument("run_dir")
    e.add_argument("--vtk", action="store_true", help="VTK files (.vtu per snapshot, .pvd series, walls)")
    e.add_argument("--out", default=None, help="output folder (default RUN_DIR/vtk)")


def cmd_export(args) -> int:
    from pardem import log
    from pardem.errors import PardemError
    from postproc.vtk import ExportError, export_vtk
    if not args.vtk:
        raise PardemError("export: choose a format (--vtk)")
    try:
        out = export_vtk(args.run_dir, args.out)
    except ExportError as e:
        raise PardemError(str(e)) from None
    log.result(f"pardem: wrote {out['snapshots']} snapshots to {out['dir']}; open {out['pvd']} in ParaView"
               + (f" (walls: {out['walls_pvd']})" if out["walls_pvd"] else ""))
    return 0


def _post_arguments(q) -> None:
    q.add_argument("run_dir")
    q.add_argument("--grid", default=None, metavar="SPEC", help="fields on a grid, e.g. x=0:1:0.05,z=0:0.5:0.05 "
                   "(docs/postproc.md)")
    q.add_argument("--time", type=float, default=None, metavar="T", help="the snapshot nearest to T s (default: "
                   "the final state)")
    q.add_argument("--surface-depth", type=float, default=None, metavar="D", help="segregation runs: the "
                   "sections with a surface layer D m thick instead of the run's segregation.surface_depth")


def cmd_post(args) -> int:
    from pardem import plugins
    from pardem.errors import PardemError

    from .post import PostError, post_run, report_line
    if not plugins.make_domain().is_root:  # under mpiexec the root alone writes the files
        return 0
    try:
        print("pardem: " + report_line(post_run(args.run_dir, grid=args.grid, time=args.time,
                                                surface_depth=args.surface_depth)))
    except PostError as e:
        raise PardemError(f"post: {e}") from None
    return 0


def _calibrate_arguments(c) -> None:
    c.add_argument("config", help="calibration file, e.g. scenarios/calibration.toml")
    c.add_argument("--out", required=True, help="output folder (one folder per run below it; resumable)")
    c.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a key of the calibration file")
    c.add_argument("--processes", type=int, default=None, help="local worker processes (not under mpiexec; "
                   "default 1); with --status: the processes the time left is shared by (default: the sweep's)")
    c.add_argument("--max-runs", type=int, default=None, help="stop after starting this many runs")
    c.add_argument("--retry-failed", action="store_true", help="run failed runs again")
    c.add_argument("--no-validation", action="store_true", help="skip the segregation validation run")
    c.add_argument("--status", action="store_true", help="where the sweep in --out stands (runs done, failed, "
                   "interrupted, to run in the current round, time left); runs nothing")


def cmd_calibrate(args) -> int:
    from .calibration import run_command  # the calibration chain (docs/calibration.md)
    return run_command(args)


def _parameters(spec: str) -> list:
    from .calibration.parameters import calibrated_sets
    return calibrated_sets(spec)


def register() -> None:
    from pardem import plugins

    from .base import KINDS, run_file
    from . import drop, field_dump, repose, segregation  # noqa: F401  (register the kinds)
    for kind in KINDS:
        plugins.add_kind_runner(kind, run_file)
    plugins.add_command("export", "convert a run folder's snapshots (e.g. to VTK for ParaView)", _export_arguments,
                        cmd_export, order=1)
    plugins.add_command("post", "post-process a run folder: DIR/post.nc (netCDF4) and DIR/figures/*.png",
                        _post_arguments, cmd_post, order=2)
    plugins.add_command("calibrate", "calibrate mu and mu_r against lab repose angles (docs/calibration.md)",
                        _calibrate_arguments, cmd_calibrate, order=4)
    plugins.set_parameters_reader(_parameters)
