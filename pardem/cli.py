"""The ``pardem`` command line: ``run``, ``bench``.

Every user error (a bad key, a missing file, a timestep above the limit) ends with one line
``pardem: error: ...`` and exit status 2, never a traceback. Under MPI (several ranks) an exception on any
rank prints ``pardem: error: [rank R] ...`` and aborts every rank (exit 2 for a user error, 1 for any other
exception), so a failing rank never leaves the others waiting.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from .errors import PardemError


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


def cmd_run(args) -> int:
    from .runner import run
    dom = _domain()
    sim = _load(args.scenario, args.set, dom)
    summary = run(sim, args.out, progress=not args.quiet)
    if dom.is_root:
        print(f"pardem: {summary['particles']} particles, {summary['steps']} steps to t = {summary['time']:.6g} s "
              f"in {summary['wall_seconds']:.1f} s wall time; {summary['contacts']} contacts at the end; "
              f"output in {args.out}")
    return 0


def cmd_bench(args) -> int:
    dom = _domain()
    sim = _load(args.scenario, args.set, dom)
    sim.step(1)  # compiles the kernels and builds the first list: not timed
    builds0 = sim.nlist.builds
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
           "ranks": dom.size, "rebuilds": int(rebuilds), "timestep": sim.dt, "cpu_seconds": cpu_seconds}
    out.update(dom.stats())
    if dom.is_root:
        print(json.dumps(out))
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pardem", description="MPI-parallel DEM for waste-rock disposal")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scenario file")
    r.add_argument("scenario")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="override a key")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.set_defaults(func=cmd_run)
    b = sub.add_parser("bench", help="time N steps of a scenario (compile and set-up left out)")
    b.add_argument("scenario")
    b.add_argument("--steps", type=int, default=1000)
    b.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    b.set_defaults(func=cmd_bench)
    return p


def _parallel_abort(message: str, code: int) -> bool:
    """Under MPI: print the message with this rank and abort all ranks (no return). False when serial."""
    from decomposition import parallel_abort
    return parallel_abort(message, code)


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except PardemError as e:
        _parallel_abort(f"pardem: error: {e}", 2)
        print(f"pardem: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pardem: interrupted", file=sys.stderr)
        return 130
    except Exception as e:
        import traceback
        from decomposition.comm import launched_by_mpi, world
        if not launched_by_mpi() or world().size <= 1:
            raise
        traceback.print_exc()  # a bug, not a user error: keep the traceback, then end every rank
        _parallel_abort(f"pardem: error: {type(e).__name__}: {e}", 1)
        raise


if __name__ == "__main__":
    sys.exit(main())
