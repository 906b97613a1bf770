"""Running a simulation to its duration with output and progress reports."""
from __future__ import annotations

import math
import signal
import sys
import threading
import time as _time
from pathlib import Path

import numpy as np

from .output import SnapshotWriter, resume_series, write_config, write_final


class Progress:
    """Progress of a long run: simulated time, percent done, particles, contacts, particle-steps per second
    and the estimated time left. A live bar on a terminal; plain periodic lines in a batch log."""

    def __init__(self, duration: float, interval_s: float = 10.0, stream=None, enabled: bool = True, clock=None):
        self.duration = duration
        self.clock = clock or _time.perf_counter
        self.interval = interval_s
        self.stream = stream or sys.stdout
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.enabled = enabled
        self.t0 = self.clock()
        self.last = self.t0
        self.steps0 = None
        self.t_sim0 = None

    def update(self, sim, force: bool = False) -> None:
        if not self.enabled:
            return
        now = self.clock()
        if self.steps0 is None:
            self.steps0, self.t_sim0, self.t0 = sim.steps, sim.time, now
            return
        if not force and now - self.last < (0.5 if self.tty else self.interval):
            return
        self.last = now
        n = sim.n_particles
        contacts = sim.contact_count()
        if not sim.domain.is_root:
            return
        wall = max(now - self.t0, 1e-9)
        rate = n * (sim.steps - self.steps0) / wall
        frac = min(1.0, sim.time / self.duration) if self.duration > 0 else 1.0
        done_sim = sim.time - self.t_sim0
        left = (self.duration - sim.time) * wall / done_sim if done_sim > 0 else math.inf
        eta = "?" if not math.isfinite(left) else _fmt_seconds(max(left, 0.0))
        text = (f"t = {sim.time:.4g} s ({100 * frac:5.1f}%)  particles {n}  contacts {contacts}  "
                f"{rate:.3g} particle-steps/s  left {eta}")
        extra = sim.domain.log_extra()
        if extra:
            text += "  " + extra
        if self.tty:
            width = 24
            fill = int(round(width * frac))
            self.stream.write("\r[" + "#" * fill + "-" * (width - fill) + "] " + text + "\x1b[K")
            if force:
                self.stream.write("\n")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()


def _fmt_seconds(s: float) -> str:
    if s < 60:
        return f"{s:.0f} s"
    if s < 3600:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


def run(sim, out_dir, progress: bool = True, stream=None, hook=None, hook_every: int = 50) -> dict:
    """Run ``sim`` to ``simulation.duration``, writing snapshots every ``output.interval``, checkpoints every
    ``output.checkpoint_every_steps`` steps or ``output.checkpoint_every_minutes`` of wall time (and at the start
    and the end), and the final state. Returns a summary dict (particles, steps and wall_seconds of this call,
    step, time, wall_seconds_total (all calls of the run), contacts, stopped_early, interrupted, resumed,
    complete).

    A simulation from :func:`pardem.checkpoint.resume` (``sim.restart`` set) continues the saved run: snapshots
    after the checkpoint are dropped and the series goes on from the next one, so it has no duplicates or gaps.
    A finished run is ``complete`` (nothing is run) unless ``simulation.duration`` grew; one that its hook
    ended stays complete whatever the duration.

    ``hook(sim)`` is called at every step number that is a multiple of ``hook_every`` (so the same steps on a
    resumed run); a scenario uses it to move walls, insert particles or end the run: a true return value stops
    the run there (the final state is still written). Everything a hook needs to go on after a restart must be
    in ``sim.schedule`` (JSON) and its random numbers must come from ``sim.rng``.

    SIGTERM (sent by batch systems before the time limit) and SIGINT stop the run at the next multiple of
    ``hook_every`` steps with a checkpoint; ``summary["interrupted"]`` is then the signal's number."""
    from . import checkpoint

    out_dir = Path(out_dir)
    dom = sim.domain
    cfg = sim.cfg
    out = cfg["output"]
    restart = sim.restart
    duration = cfg["simulation"]["duration"]
    interval = out["interval"] or (restart or {}).get("interval") or duration / 100.0
    t_wall = _time.perf_counter()
    steps0 = sim.steps
    summary = {"stopped_early": False, "interrupted": None, "complete": False,
               "resumed": None if restart is None else (restart["time"], restart["steps"])}

    wall_before = float((restart or {}).get("wall_seconds", 0.0))

    def result():
        wall = _time.perf_counter() - t_wall
        return dict(summary, particles=sim.n_particles, steps=sim.steps - steps0, step=sim.steps, time=sim.time,
                    wall_seconds=wall, wall_seconds_total=wall_before + wall, contacts=sim.contact_count())

    if restart is not None and restart.get("finished") and (duration <= restart["duration"] * (1 + 1e-12)
                                                            or restart.get("stopped_early")):
        # nothing left to do (a run its hook ended is not extended by a longer duration): files left as they are
        summary.update(complete=True, stopped_early=bool(restart.get("stopped_early")))
        return result()
    if dom.is_root:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_config(out_dir, cfg)
    writer = None
    if dom.is_root:  # a resumed series keeps the snapshots that precede the checkpoint (docs/output.md)
        writer = SnapshotWriter(out_dir, sim.walls) if restart is None else resume_series(out_dir, sim.walls, restart)
    if restart is None or (restart["steps"] == 0 and restart.get("snapshots") == 0):
        k = [0]  # the t = 0 snapshot comes after the first checkpoint, as every snapshot of a checkpoint's step
    elif restart.get("interval") == interval:
        k = [restart["next_snapshot"]]
    else:
        k = [int(math.floor(sim.time / interval + 1e-3)) + 1]
    prog = Progress(duration, out["progress_interval"], stream, enabled=progress)
    every_steps = out["checkpoint_every_steps"]
    every_s = 60.0 * out["checkpoint_every_minutes"]
    last_ck = [sim.steps, _time.perf_counter()]

    def snapshot():
        g = sim.gathered()
        if dom.is_root:
            writer.write(g, sim.time, sim.steps, sim.walls)

    def save(finished=False):
        if dom.is_root:
            writer.sync()  # the snapshots the checkpoint counts on are on disk before it is
        checkpoint.save(sim, out_dir, {"next_snapshot": k[0], "snapshots": writer.rows if writer else None,
                                       "interval": interval, "duration": duration,
                                       "finished": finished, "stopped_early": summary["stopped_early"],
                                       "wall_seconds": wall_before + _time.perf_counter() - t_wall})
        last_ck[:] = [sim.steps, _time.perf_counter()]

    def every(s):
        prog.update(s)
        if hook is not None and s.steps % hook_every == 0 and hook(s):
            summary["stopped_early"] = True
            raise _Stop
        by_steps = every_steps > 0 and s.steps - last_ck[0] >= every_steps
        by_time = every_s > 0 and _time.perf_counter() - last_ck[1] >= every_s
        flags = dom.sum(np.array([float(by_time), float(signals.got is not None)]))
        if flags[1] > 0:  # a signal on any rank stops every rank
            summary["interrupted"] = int(dom.max(signals.got or 0))
            save()
            raise _Stop
        if (by_steps or flags[0] > 0) and s.time < duration - 1e-3 * s.dt:  # at the end: the final one
            save()

    with _Signals() as signals:
        if restart is None:
            save()
        prog.update(sim)
        while sim.time < duration - 1e-3 * sim.dt:
            t_next = min(k[0] * interval, duration)
            try:
                sim.run_to(t_next, callback=every, every=hook_every)
            except _Stop:
                pass
            if summary["interrupted"]:
                prog.update(sim, force=True)
                return result()
            if sim.time >= k[0] * interval - 1e-3 * sim.dt or summary["stopped_early"]:
                snapshot()
                k[0] = int(math.floor(sim.time / interval + 1e-3)) + 1
            if summary["stopped_early"]:
                break
        prog.update(sim, force=True)
        g = sim.gathered()
        keys, hist = checkpoint.gathered_history(sim)
        if dom.is_root:
            write_final(out_dir, g, sim.time, sim.steps, sim.walls, keys, hist)
        save(finished=True)
    return result()


class _Signals:
    """SIGTERM and SIGINT set ``got`` (the runner then checkpoints and stops); a second one acts as usual."""

    SIGNALS = (signal.SIGTERM, signal.SIGINT)

    def __init__(self):
        self.got = None
        self.previous = {}

    def _handle(self, signum, frame):
        self.got = signum
        signal.signal(signum, self.previous.get(signum, signal.SIG_DFL))

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self.previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc):
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        return False


class _Stop(Exception):
    pass
