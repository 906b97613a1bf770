"""The ``pardem`` command line: ``run``, ``bench`` and ``schema``, and the commands that plug-ins register
(:mod:`pardem.plugins`: ``export``, ``post``, ``calibrate`` from ``scenarios``).

Every user error (a bad key, a missing file, a timestep above the limit) ends with one line
``pardem: error: ...`` and exit status 2, never a traceback; a run folder that cannot be written (no space left,
read-only) exits 74 and a scenario whose own checks fail exits 3 (:mod:`pardem.errors`). Under MPI (several
ranks) an exception on any rank prints ``pardem: error: [rank R] ...`` and aborts every rank with that status
(1 for any other exception), so a failing rank never leaves the others waiting.

``pardem run`` checks in this order, so that nothing is written or deleted for a bad input: the scenario file
and its keys; ``--out`` (not a file, writable) and the folder's lock (:mod:`pardem.lock`: a second run into
the same folder is refused at once); the resume from the folder's checkpoint, or the new run built (particles,
walls, timestep); only then does ``--fresh`` delete the old run. Messages go through :mod:`pardem.log`
(``--quiet``: the closing summary, warnings and errors only), and with the progress lines into ``DIR/run.log``
(:func:`pardem.runlog.run_log`, from the moment the folder's lock is held).
"""
from __future__ import annotations

import argparse
import json
import resource
import sys
import time

from . import log, plugins, runlog
from .errors import EXIT_INPUT, PardemError
from .version import __version__


def _domain():
    return plugins.make_domain()


def _load(path, overrides, domain):
    from .simulation import Simulation
    plugins.load()  # the scenario kinds' sections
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
        read = plugins.parameters_reader()
        if read is None:
            raise PardemError(f"--parameters: no calibration plug-in is registered{plugins.missing_text()}")
        args.set = read(args.parameters) + args.set
    dom = _domain()
    out = check_out_dir(args.out)
    kind = _scenario_kind(args.scenario, args.set)
    if kind != "generic" and kind in plugins.KIND_RUNNERS:  # a scenario kind runs its own schedule
        with DomainLock(out, dom):
            return plugins.KIND_RUNNERS[kind](args.scenario, args.set, out, progress=not args.quiet, domain=dom,
                                              fresh=args.fresh)
    cfg = _validated(args.scenario, args.set)
    with DomainLock(out, dom), runlog.run_log(out, dom):
        sim = None if args.fresh else checkpoint.open_run(out, cfg, dom)
        # a new run is built (and so checked) before --fresh deletes the old one, inside run()
        if sim is None:
            log.info("pardem: building the run: particles, walls, the first neighbour list and the kernels "
                     "(compiled on a machine's first run, about 10 s; loaded from the cache afterwards)")
        sim = sim or Simulation(cfg, domain=dom)
        summary = run(sim, out, progress=not args.quiet, fresh=args.fresh)
        if summary["complete"] or summary["interrupted"]:
            return _run_end(summary, out, dom)
        log.result(f"pardem: {summary['particles']} particles, {summary['steps']} steps to t = "
                   f"{summary['time']:.6g} s in {summary['wall_seconds']:.1f} s wall time; "
                   f"{summary['contacts'] + summary['wall_contacts']} contacts at the end "
                   f"({summary['wall_contacts']} with walls); output in {out}")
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
    # memory (docs: bench/README.md): the arrays that grow with the particles, per particle of the rank holding
    # the most, and the process's peak resident set (MB, the largest rank), the interpreter and compiler included
    out["bytes_per_particle"] = dom.max(sim.held_bytes() / max(sim.state.n_local, 1))
    out["peak_rss_MB"] = dom.max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
    out.update(dom.stats())
    if dom.is_root:
        print(json.dumps(out))
    return 0


def cmd_schema(args) -> int:
    from .config import schema_markdown
    plugins.load()
    print(schema_markdown())
    return 0


def _run_arguments(r) -> None:
    r.add_argument("scenario")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="override a key")
    r.add_argument("--parameters", default=None, metavar="FILE:NAME",
                   help="calibrated mu and mu_r from a calibration.json, e.g. runs/calibration/calibration.json:89 "
                        "(an extrapolated Dmax in mm, or a specimen); --set lines given too win")
    r.add_argument("--quiet", action="store_true", help="no progress output on the terminal (DIR/run.log still "
                   "gets it)")
    r.add_argument("--fresh", action="store_true", help="delete the run in --out and start over (default: "
                   "resume from its checkpoint)")


def _bench_arguments(b) -> None:
    b.add_argument("scenario")
    b.add_argument("--steps", type=int, default=1000)
    b.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")


#: the engine's own commands; the plug-ins add export, post and calibrate (orders 1, 2, 4)
ENGINE_COMMANDS = (
    plugins.Command("run", "run a scenario file", _run_arguments, cmd_run, 0),
    plugins.Command("bench", "time N steps of a scenario (compile and set-up left out)", _bench_arguments,
                    cmd_bench, 3),
    plugins.Command("schema", "print the reference of every scenario key (Markdown)", lambda q: None,
                    cmd_schema, 5),
)


def parser() -> argparse.ArgumentParser:
    """The command line: the engine's commands and the registered ones (:mod:`pardem.plugins`), by order."""
    p = argparse.ArgumentParser(prog="pardem", description="MPI-parallel DEM for waste-rock disposal")
    p.add_argument("--version", action="version", version=f"pardem {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    plugins.load()
    for c in sorted((*ENGINE_COMMANDS, *plugins.COMMANDS.values()), key=lambda c: c.order):
        q = sub.add_parser(c.name, help=c.help)
        c.arguments(q)
        q.set_defaults(func=c.run)
    return p


#: the commands that scenarios/ registers: named when its plug-in is missing
PLUGIN_COMMANDS = ("export", "post", "calibrate")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    p = parser()
    if argv and argv[0] in PLUGIN_COMMANDS and argv[0] not in plugins.COMMANDS:
        return _fail(f"{argv[0]}: the command is not registered{plugins.missing_text()}", EXIT_INPUT)
    args = p.parse_args(argv)
    log.configure(quiet=getattr(args, "quiet", False))
    try:
        return args.func(args)
    except PardemError as e:
        return _fail(str(e), e.exit_code)
    except MemoryError:
        return _fail("out of memory: the scenario needs more memory than this machine has (fewer particles: "
                     "psd.max_particles, the specimen mass, a larger psd.min_size_mm; or more ranks)", EXIT_INPUT)
    except KeyboardInterrupt:
        # SIGINT before the run's own handler is in place (start-up, the restart), or a second one: a rank that
        # ended here alone would leave the others waiting in a collective for ever, so under MPI every rank ends
        plugins.parallel_abort("pardem: interrupted before the run could stop at a checkpoint: every rank ends; "
                               "the last checkpoint written, if any, is intact", 130)
        print("pardem: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head & co.
        return 0
    except Exception as e:
        import traceback
        if plugins.world_size() <= 1:
            raise
        traceback.print_exc()  # a bug, not a user error: keep the traceback, then end every rank
        plugins.parallel_abort(f"pardem: error: {type(e).__name__}: {e}", 1)
        raise


def _fail(message: str, code: int) -> int:
    """One line on stderr and the exit status; under MPI every rank is ended with that status."""
    plugins.parallel_abort(f"pardem: error: {message}", code)
    print(f"pardem: error: {message}", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
