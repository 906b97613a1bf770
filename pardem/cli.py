"""The ``pardem`` command line: ``run``, ``export``, ``post``, ``bench``, ``calibrate``.

Every user error (a bad key, a missing file, a timestep above the limit) ends with one line
``pardem: error: ...`` and exit status 2, never a traceback; a run folder that cannot be written (no space left,
read-only) exits 74 and a scenario whose own checks fail exits 3 (:mod:`pardem.errors`). Under MPI (several
ranks) an exception on any rank prints ``pardem: error: [rank R] ...`` and aborts every rank with that status
(1 for any other exception), so a failing rank never leaves the others waiting.

``pardem run`` checks in this order, so that nothing is written or deleted for a bad input: the scenario file
and its keys; ``--out`` (not a file, writable) and the folder's lock (:mod:`pardem.lock`: a second run into
the same folder is refused at once); the resume from the folder's checkpoint, or the new run built (particles,
walls, timestep); only then does ``--fresh`` delete the old run. Messages go through :mod:`pardem.log`
(``--quiet``: warnings and errors only).
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from . import log
from .errors import EXIT_INPUT, PardemError


def _domain():
    from decomposition import make_domain
    return make_domain()


def _load(path, overrides, domain):
    from .simulation import Simulation
    try:
        import scenarios  # noqa: F401  (registers the scenario kinds)
    except ImportError:
        pass
    return Simulation.from_toml(path, overrides=overrides, domain=domain)


def _scenario_kind(path, overrides) -> str:
    """[scenario].kind of a scenario file after the --set overrides ("generic" when absent)."""
    from . import config as cfgmod
    raw = cfgmod.apply_overrides(cfgmod.load_toml(path), list(overrides))
    sec = raw.get("scenario", {})
    return sec.get("kind", "generic") if isinstance(sec, dict) else "generic"


def cmd_run(args) -> int:
    from . import checkpoint
    from .lock import DomainLock, check_out_dir
    from .runner import run
    from .simulation import Simulation
    if args.parameters:  # calibrated values first: an explicit --set wins
        from scenarios.calibration.parameters import calibrated_sets
        args.set = calibrated_sets(args.parameters) + args.set
    dom = _domain()
    out = check_out_dir(args.out)
    kind = _scenario_kind(args.scenario, args.set)
    if kind != "generic":
        import scenarios  # a scenario kind (drop, repose, segregation) runs its own schedule
        with DomainLock(out, dom):
            return scenarios.run_file(args.scenario, args.set, out, progress=not args.quiet, domain=dom,
                                      fresh=args.fresh)
    cfg = _validated(args.scenario, args.set)
    with DomainLock(out, dom):
        sim = None if args.fresh else checkpoint.open_run(out, cfg, dom)
        # a new run is built (and so checked) before --fresh deletes the old one, inside run()
        if sim is None:
            log.info("pardem: building the run: particles, walls, the first neighbour list and the kernels "
                     "(compiled on a machine's first run, about 10 s; loaded from the cache afterwards)")
        sim = sim or Simulation(cfg, domain=dom)
        summary = run(sim, out, progress=not args.quiet, fresh=args.fresh)
    if summary["complete"] or summary["interrupted"]:
        return _run_end(summary, out, dom)
    log.result(f"pardem: {summary['particles']} particles, {summary['steps']} steps to t = {summary['time']:.6g} s "
               f"in {summary['wall_seconds']:.1f} s wall time; {summary['contacts'] + summary['wall_contacts']} "
               f"contacts at the end ({summary['wall_contacts']} with walls); output in {out}")
    return 0


def _validated(path, overrides) -> dict:
    """The scenario file with its --set overrides, validated (every key, the particle files' paths)."""
    from . import config as cfgmod
    from pathlib import Path
    cfgmod.load_plugins()  # registers the scenario kinds and [decomposition] before validating
    raw = cfgmod.apply_overrides(cfgmod.load_toml(path), list(overrides))
    return cfgmod.validate(raw, Path(path).parent)


def _run_end(summary, out, dom) -> int:
    if not dom.is_root:
        return 128 + summary["interrupted"] if summary["interrupted"] else 0
    if summary["complete"]:
        log.result(f"pardem: the run in {out} is complete (t = {summary['time']:.6g} s); nothing to do (a longer "
                 "simulation.duration extends it, --fresh starts over)")
        return 0
    import signal
    name = signal.Signals(summary["interrupted"]).name
    log.warning(f"pardem: stopped by {name} at t = {summary['time']:.6g} s (step {summary['step']}); "
                f"checkpoint written; the same command continues the run")
    return 128 + summary["interrupted"]


def cmd_export(args) -> int:
    from .export_vtk import export_vtk
    if not args.vtk:
        raise PardemError("export: choose a format (--vtk)")
    out = export_vtk(args.run_dir, args.out)
    log.result(f"pardem: wrote {out['snapshots']} snapshots to {out['dir']}; open {out['pvd']} in ParaView"
               + (f" (walls: {out['walls_pvd']})" if out["walls_pvd"] else ""))
    return 0


def cmd_post(args) -> int:
    from postproc.post import PostError, post_run, report_line  # its logic: postproc/post.py
    if not _domain().is_root:  # under mpiexec the root alone writes the files
        return 0
    try:
        print("pardem: " + report_line(post_run(args.run_dir, grid=args.grid, time=args.time,
                                                surface_depth=args.surface_depth)))
    except PostError as e:
        raise PardemError(f"post: {e}") from None
    return 0


def cmd_bench(args) -> int:
    if args.steps < 1:
        raise PardemError(f"--steps: must be a positive number of steps, got {args.steps}")
    dom = _domain()
    sim = _load(args.scenario, args.set, dom)
    sim.step(1)  # compiles the kernels and builds the first list: not timed
    builds0 = sim.nlist.builds
    sim.timing = dict.fromkeys(sim.timing, 0.0)
    dom.barrier()
    t0 = time.perf_counter()
    c0 = time.process_time()
    sim.step(args.steps)
    dom.barrier()
    seconds = dom.max(time.perf_counter() - t0)
    # CPU seconds of the slowest rank: on a shared host, unlike wall time, it leaves out the time this
    # process was waiting for a core (time spent polling in MPI still counts)
    cpu_seconds = dom.max(time.process_time() - c0)
    n = sim.n_particles
    rebuilds = dom.max(sim.nlist.builds - builds0)
    out = {"code": "pardem", "particles": n, "steps": args.steps, "seconds": seconds,
           "particle_steps_per_s": n * args.steps / seconds if seconds > 0 else float("inf"),
           "contacts_per_particle": 2.0 * sim.contact_count() / n if n else 0.0,
           "ranks": dom.size, "rebuilds": int(rebuilds), "timestep": sim.dt, "cpu_seconds": cpu_seconds,
           # seconds per part of the step (pardem.simulation): the slowest and the fastest rank
           "timing_max": {k: dom.max(v) for k, v in sim.timing.items()},
           "timing_min": {k: dom.min(v) for k, v in sim.timing.items()}}
    out.update(dom.stats())
    if dom.is_root:
        print(json.dumps(out))
    return 0


def cmd_calibrate(args) -> int:
    from scenarios.calibration import run_command  # the calibration chain (docs/calibration.md)
    return run_command(args)


def cmd_schema(args) -> int:
    from .config import schema_markdown
    try:
        import scenarios  # noqa: F401
    except ImportError:
        pass
    print(schema_markdown())
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pardem", description="MPI-parallel DEM for waste-rock disposal")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scenario file")
    r.add_argument("scenario")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="override a key")
    r.add_argument("--parameters", default=None, metavar="FILE:NAME",
                   help="calibrated mu and mu_r from a calibration.json, e.g. runs/calibration/calibration.json:89 "
                        "(an extrapolated Dmax in mm, or a specimen); --set lines given too win")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.add_argument("--fresh", action="store_true", help="delete the run in --out and start over (default: "
                   "resume from its checkpoint)")
    r.set_defaults(func=cmd_run)
    e = sub.add_parser("export", help="convert a run folder's snapshots (e.g. to VTK for ParaView)")
    e.add_argument("run_dir")
    e.add_argument("--vtk", action="store_true", help="VTK files (.vtu per snapshot, .pvd series, walls)")
    e.add_argument("--out", default=None, help="output folder (default RUN_DIR/vtk)")
    e.set_defaults(func=cmd_export)
    q = sub.add_parser("post", help="post-process a run folder: DIR/post.nc (netCDF4) and DIR/figures/*.png")
    q.add_argument("run_dir")
    q.add_argument("--grid", default=None, metavar="SPEC", help="fields on a grid, e.g. x=0:1:0.05,z=0:0.5:0.05 "
                   "(docs/postproc.md)")
    q.add_argument("--time", type=float, default=None, metavar="T", help="the snapshot nearest to T s (default: "
                   "the final state)")
    q.add_argument("--surface-depth", type=float, default=None, metavar="D", help="segregation runs: the "
                   "sections with a surface layer D m thick instead of the run's segregation.surface_depth")
    q.set_defaults(func=cmd_post)
    b = sub.add_parser("bench", help="time N steps of a scenario (compile and set-up left out)")
    b.add_argument("scenario")
    b.add_argument("--steps", type=int, default=1000)
    b.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    b.set_defaults(func=cmd_bench)
    c = sub.add_parser("calibrate", help="calibrate mu and mu_r against lab repose angles (docs/calibration.md)")
    c.add_argument("config", help="calibration file, e.g. scenarios/calibration.toml")
    c.add_argument("--out", required=True, help="output folder (one folder per run below it; resumable)")
    c.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a key of the calibration file")
    c.add_argument("--processes", type=int, default=1, help="local worker processes (not under mpiexec)")
    c.add_argument("--max-runs", type=int, default=None, help="stop after starting this many runs")
    c.add_argument("--retry-failed", action="store_true", help="run failed runs again")
    c.add_argument("--no-validation", action="store_true", help="skip the segregation validation run")
    c.add_argument("--status", action="store_true", help="where the sweep in --out stands (runs done, failed, "
                   "interrupted, to run in the current round, time left); runs nothing")
    c.set_defaults(func=cmd_calibrate)
    s = sub.add_parser("schema", help="print the reference of every scenario key (Markdown)")
    s.set_defaults(func=cmd_schema)
    return p


def _parallel_abort(message: str, code: int) -> bool:
    """Under MPI: print the message with this rank and abort all ranks (no return). False when serial."""
    from decomposition import parallel_abort
    return parallel_abort(message, code)


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    log.configure(quiet=getattr(args, "quiet", False))
    try:
        return args.func(args)
    except PardemError as e:
        return _fail(str(e), e.exit_code)
    except MemoryError:
        return _fail("out of memory: the scenario needs more memory than this machine has (fewer particles: "
                     "psd.max_particles, the specimen mass, a larger psd.min_size_mm; or more ranks)", EXIT_INPUT)
    except KeyboardInterrupt:
        print("pardem: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head & co.
        return 0
    except Exception as e:
        import traceback
        from decomposition.comm import launched_by_mpi, world
        if not launched_by_mpi() or world().size <= 1:
            raise
        traceback.print_exc()  # a bug, not a user error: keep the traceback, then end every rank
        _parallel_abort(f"pardem: error: {type(e).__name__}: {e}", 1)
        raise


def _fail(message: str, code: int) -> int:
    """One line on stderr and the exit status; under MPI every rank is ended with that status."""
    _parallel_abort(f"pardem: error: {message}", code)
    print(f"pardem: error: {message}", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
