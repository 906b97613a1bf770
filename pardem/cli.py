"""The ``pardem`` command line: ``run``, ``bench``.

Every user error (a bad key, a missing file, a timestep above the limit) ends with one line
``pardem: error: ...`` and exit status 2, never a traceback.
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


def _scenario_kind(path, overrides) -> str:
    """[scenario].kind of a scenario file after the --set overrides ("generic" when absent)."""
    from . import config as cfgmod
    raw = cfgmod.apply_overrides(cfgmod.load_toml(path), list(overrides))
    sec = raw.get("scenario", {})
    return sec.get("kind", "generic") if isinstance(sec, dict) else "generic"


def cmd_run(args) -> int:
    from .runner import run
    dom = _domain()
    if _scenario_kind(args.scenario, args.set) != "generic":
        import scenarios  # a scenario kind (drop, repose, segregation) runs its own schedule
        return scenarios.run_file(args.scenario, args.set, args.out, progress=not args.quiet, domain=dom)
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
    sim.step(args.steps)
    dom.barrier()
    seconds = dom.max(time.perf_counter() - t0)
    n = sim.n_particles
    rebuilds = dom.max(sim.nlist.builds - builds0)
    out = {"code": "pardem", "particles": n, "steps": args.steps, "seconds": seconds,
           "particle_steps_per_s": n * args.steps / seconds if seconds > 0 else float("inf"),
           "contacts_per_particle": 2.0 * sim.contact_count() / n if n else 0.0,
           "ranks": dom.size, "rebuilds": int(rebuilds), "timestep": sim.dt}
    if dom.is_root:
        print(json.dumps(out))
    return 0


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
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.set_defaults(func=cmd_run)
    b = sub.add_parser("bench", help="time N steps of a scenario (compile and set-up left out)")
    b.add_argument("scenario")
    b.add_argument("--steps", type=int, default=1000)
    b.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    b.set_defaults(func=cmd_bench)
    s = sub.add_parser("schema", help="print the reference of every scenario key (Markdown)")
    s.set_defaults(func=cmd_schema)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except PardemError as e:
        print(f"pardem: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pardem: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into head & co.
        return 0


if __name__ == "__main__":
    sys.exit(main())
