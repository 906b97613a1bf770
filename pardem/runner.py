"""Running a simulation to its duration with output and progress reports."""
from __future__ import annotations

import math
import sys
import time as _time
from pathlib import Path

import numpy as np

from .output import SnapshotWriter, write_config, write_final


class Progress:
    """Progress of a long run: simulated time, percent done, particles, contacts, particle-steps per second
    and the estimated time left. A live bar on a terminal; plain periodic lines in a batch log."""

    def __init__(self, duration: float, interval_s: float = 10.0, stream=None, enabled: bool = True):
        self.duration = duration
        self.interval = interval_s
        self.stream = stream or sys.stdout
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.enabled = enabled
        self.t0 = _time.perf_counter()
        self.last = self.t0
        self.steps0 = None
        self.t_sim0 = None

    def update(self, sim, force: bool = False) -> None:
        if not self.enabled:
            return
        now = _time.perf_counter()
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
    """Run ``sim`` to ``simulation.duration``, writing snapshots every ``output.interval`` and the final
    state. Returns a summary dict (particles, steps, time, wall_seconds, contacts, stopped_early).

    ``hook(sim)`` is called every ``hook_every`` steps; a scenario uses it to move walls, insert particles or
    end the run: a true return value stops the run there (the final state is still written)."""
    out_dir = Path(out_dir)
    dom = sim.domain
    cfg = sim.cfg
    duration = cfg["simulation"]["duration"]
    interval = cfg["output"]["interval"] or duration / 100.0
    if dom.is_root:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_config(out_dir, cfg)
    writer = SnapshotWriter(out_dir, sim.walls) if dom.is_root else None
    prog = Progress(duration, cfg["output"]["progress_interval"], stream, enabled=progress)
    t_wall = _time.perf_counter()
    steps0 = sim.steps

    def snapshot():
        g = sim.gathered()
        if dom.is_root:
            writer.write(g, sim.time, sim.steps, sim.walls)

    stop = [False]

    def every(s):
        prog.update(s)
        if hook is not None and hook(s):
            stop[0] = True
            raise _Stop

    snapshot()
    prog.update(sim)
    k = 1
    while sim.time < duration - 1e-3 * sim.dt and not stop[0]:
        t_next = min(k * interval, duration)
        try:
            sim.run_to(t_next, callback=every, every=hook_every)
        except _Stop:
            pass
        if sim.time >= k * interval - 1e-3 * sim.dt or stop[0]:
            snapshot()
            k = int(math.floor(sim.time / interval + 1e-3)) + 1
    prog.update(sim, force=True)
    g = sim.gathered()
    keys, hist = sim.nlist.history_table()
    keys = dom.gather_array(keys)
    hist = dom.gather_array(hist)
    if dom.is_root:
        keys, first = np.unique(keys, return_index=True)
        write_final(out_dir, g, sim.time, sim.steps, sim.walls, keys, hist[first])
    return {"particles": sim.n_particles, "steps": sim.steps - steps0, "time": sim.time,
            "wall_seconds": _time.perf_counter() - t_wall, "contacts": sim.contact_count(),
            "stopped_early": stop[0]}


class _Stop(Exception):
    pass
