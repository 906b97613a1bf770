"""`pardem calibrate CONFIG.toml --out DIR`: mu and mu_r of every specimen against its lab repose angle, their
trends against Dmax, the extrapolation to the segregation test (89 mm) and the field (1 m), the validation
run, and the report (docs/calibration.md is the how-to).

Modules: :mod:`.config` (the calibration file), :mod:`.runs` (one run in its folder), :mod:`.search` (the
study's procedure and the iso-angle curves), :mod:`.fit` (pure fits), :mod:`.driver` (rounds on a task farm,
upscaling), :mod:`.control` (how a sweep stops before its end: ``Paused``, ``Stopped``), :mod:`.validation`
(the segregation run), :mod:`.report` (json, nc, md), :mod:`.plots` (the report's figures), :mod:`.farm` (the
farm interface: serial, local processes; MPI in :mod:`decomposition.farm`), :mod:`.status` (``--status``),
:mod:`.parameters` (a calibration.json's values as ``--set`` lines, ``pardem run --parameters``).
"""
from __future__ import annotations

from pathlib import Path


def run_command(args) -> int:
    """The `calibrate` subcommand (pardem.cli): exit 0 when the sweep and report are complete or paused by
    ``--max-runs``, 128 + N when stopped by signal N (the same command continues). Its lines go to
    ``OUT/run.log`` too, and ``OUT/farm.json`` says which farm runs the sweep (``--status`` reads it)."""
    import scenarios  # noqa: F401  (registers the scenario kinds)
    from pardem import runlog

    from . import config, status
    from .farm import make_farm
    cfg = config.load(args.config, args.set)
    if args.processes is not None and args.processes < 1:
        from pardem.errors import PardemError
        raise PardemError(f"--processes: must be a positive number of processes, got {args.processes}")
    if getattr(args, "status", False):
        return _status(cfg, args)
    farm = make_farm(args.processes or 1)
    try:
        with runlog.run_log(args.out, farm, started=True) as run_log:
            if farm.is_root:
                status.write_farm(args.out, farm)
            return _sweep(cfg, args, farm, run_log)
    finally:
        farm.close()


def _sweep(cfg, args, farm, run_log) -> int:
    """The sweep, the report and the closing lines (on the root; to ``OUT/run.log`` too)."""
    from pardem import log

    from . import control, driver, report
    try:
        result = driver.run_sweep(cfg, args.out, farm, max_runs=args.max_runs, retry_failed=args.retry_failed,
                                  validate=not args.no_validation, run_log=run_log)
    except control.Paused as p:
        if farm.is_root:
            log.warning(f"pardem: calibrate: {p}")
        return 0
    except control.Stopped as e:
        import signal
        if farm.is_root:
            log.warning(f"pardem: calibrate: stopped by {signal.Signals(e.signal).name}; the runs in progress "
                        "wrote their checkpoints; the same command continues the sweep")
        return 128 + e.signal
    if farm.is_root:
        paths = report.write_all(result, cfg, args.out)
        lines, warnings = report.command_lines(result, cfg, paths["md"])
        log.result("\n".join(lines))
        for w in warnings:
            log.warning(w)
    return 0


def _status(cfg, args) -> int:
    """``--status``: the sweep replayed from its folders with no run allowed to start (driver ``max_runs`` 0)."""
    from decomposition.comm import launched_by_mpi, world

    from . import control, driver, status
    from .farm import SerialFarm
    if launched_by_mpi() and world().rank != 0:  # under mpiexec the root alone reports
        return 0
    if not Path(args.out).is_dir():
        print(f"pardem: calibrate: {args.out} holds no sweep yet (nothing run)")
        return 0
    try:
        result = driver.run_sweep(cfg, args.out, SerialFarm(), max_runs=0, validate=not args.no_validation,
                                  log=lambda *a, **k: None)
    except control.Paused as p:
        print("\n".join(status.lines(p, status.workers(args.out, args.processes), cfg)))
        return 0
    print(f"pardem: calibrate: the sweep is complete: {driver.counts_line(result['sweep'])}; the same command "
          "without --status writes the report")
    return 0
