"""The progress line of a run: simulated time, percent done, the stage or dump it is in, particles, contacts,
particle-steps per second and the wall time left.

Percent and time left follow simulated time. A run ends at ``simulation.duration``, or earlier when its
scenario's schedule ends it (a cone at rest); the scenario says where the run stands with a
:class:`Position`: the stage or dump, when it began, the latest simulated time it can end at (its bound: the
fill's ``settle_time``, the lift's length, a dump's ``max_interval``) and the latest time the whole run can end
at. Percent done is ``t / end``, so it rises inside every stage with the simulated time and jumps up when a
stage ends before its bound. The time left is ``(end - t)`` at the run's overall rate, simulated seconds per
wall second since the first stretch of steps (the compilation left out): at a constant rate it only falls,
also when a stage ends. When ``end`` is only a bound (the run may stop earlier), the line says "left at
most".

A run whose particles grow (a pile dump by dump) costs more per simulated second as it goes, so its
scenario also gives the work left, ``Position.work_s``: particle-seconds, the sum over what is still to run of
particles x simulated seconds (the dumps to come with the particles they will add). The time left is then that
work at the run's overall rate of particle-seconds per wall second, W_done / wall, with W_done the sum of
n_(i-1) (t_i - t_(i-1)) over the progress lines (n_i the particles at line i: a pile that grew between two
lines is counted at its earlier size, so the rate errs low and the time left high), and the cost of the pile
to come is counted before it is there.

Cost: the line is composed at the runner's hook steps (every 50 steps) only when its wall-clock interval has
passed; between two lines an update reads the clock and compares it.
"""
from __future__ import annotations

import math
import sys
import time as _time
from dataclasses import dataclass


@dataclass
class Position:
    """Where a run stands in its scenario's schedule (all times simulated, s).

    ``label``: the stage or dump ("stage lift (2 of 3)", "dump 3 of 60"); ``start_s``, ``bound_s``: when it
    began and the latest time it ends at (None: not known); ``end_s``: the latest time the run ends at
    (capped at ``simulation.duration``; ``math.inf``: by the duration alone); ``exact``: the run ends at
    ``end_s`` (not merely by it); ``done``: the schedule has ended; ``work_s``: particle-seconds still to run
    at most, to ``end_s`` (None: the particles stay as they are, the time left follows simulated time)."""

    label: str = ""
    start_s: float | None = None
    bound_s: float | None = None
    end_s: float = math.inf
    exact: bool = False
    done: bool = False
    work_s: float | None = None


class Progress:
    """Progress reports of a long run (module docstring): a live bar on a terminal, plain periodic lines in a
    batch log, and the same plain lines every ``interval_s`` of wall time in the run's log file
    (``logfile.line(text)``, :func:`pardem.runlog.run_log`).

    Honest numbers: the first call, before any step, says that the kernels are being compiled (or loaded from
    numba's cache) and the first neighbour list built; the rate and the time left are measured from the end of
    that first stretch of steps, so the compilation does not count as a slow rate. ``schedule(sim)``, when
    given, returns the :class:`Position` of the scenario's schedule; without it the run ends at ``duration``.

    ``enabled``: the stream gets the lines; ``logged``: the log file does (on the root rank, when given). Both
    must be the same on every rank: an update may be collective."""

    def __init__(self, duration: float, interval_s: float = 10.0, stream=None, enabled: bool = True, clock=None,
                 schedule=None, logfile=None, logged: bool = False):
        self.duration = duration
        self.clock = clock or _time.perf_counter
        self.interval = interval_s
        self.stream = stream or sys.stdout
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.show = enabled
        self.logfile = logfile
        self.enabled = enabled or logged or logfile is not None
        self.schedule = schedule
        self.t0 = self.clock()
        self.last = self.last_file = self.t0
        self.steps0 = None
        self.t_sim0 = None
        self.warm = False
        self.work_done = 0.0  # particle-seconds (particles x simulated s) since the first stretch of steps
        self.t_line = None    # simulated time of the last line
        self.n_line = 0       # and its particles

    def position(self, sim) -> Position:
        """The scenario's :class:`Position`, its stage's bound and its end capped at the duration (without a
        schedule: the run ends at the duration)."""
        pos = self.schedule(sim) if self.schedule is not None else Position(end_s=self.duration, exact=True)
        pos.end_s = min(pos.end_s, self.duration)
        if pos.bound_s is not None:
            pos.bound_s = min(pos.bound_s, pos.end_s)
        return pos

    def fraction(self, sim, pos: Position) -> float:
        """Done, 0 to 1: simulated time over the latest end of the run."""
        if pos.done or pos.end_s <= 0.0:
            return 1.0
        return min(1.0, max(0.0, sim.time / pos.end_s))

    def _write(self, text: str, frac, end: bool, to_file: bool = True) -> None:
        if self.logfile is not None and to_file:
            self.logfile.line(text)
        if not self.show:
            return
        if self.tty:
            width = 24
            fill = int(round(width * (frac or 0.0)))
            self.stream.write("\r[" + "#" * fill + "-" * (width - fill) + "] " + text + "\x1b[K")
            if end:
                self.stream.write("\n")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def update(self, sim, force: bool = False) -> None:
        if not self.enabled:
            return
        now = self.clock()
        root = sim.domain.is_root
        if self.steps0 is None:  # before the first step
            self.steps0, self.t_sim0, self.t0 = sim.steps, sim.time, now
            if root:
                self._write(f"t = {sim.time:.4g} s: compiling the kernels (or loading them from the cache) and "
                            "building the first neighbour list", None, self.tty)
            return
        if not self.warm:
            if sim.steps == self.steps0 and not force:
                return
            # the first stretch of steps held the compilation: the rate is measured from here on
            self.warm = True
            first = now - self.t0
            self.steps0, self.t_sim0, self.t0, self.last, self.last_file = sim.steps, sim.time, now, now, now
            self.t_line, self.n_line = sim.time, sim.n_particles
            if root:
                self._write(f"t = {sim.time:.4g} s: ready after {first:.1f} s (compilation and set-up); "
                            "measuring the rate", None, self.tty)
            if not force:
                return
        shown = self.show and self.tty
        due = force or now - self.last >= (0.5 if shown else self.interval)
        if sim.domain.size > 1:
            due = sim.domain.bcast(due)  # the root's clock decides: the counts below are collective
        if not due:
            return
        self.last = now
        n = sim.n_particles
        self.work_done += self.n_line * (sim.time - self.t_line)
        self.t_line, self.n_line = sim.time, n
        ball = sim.contact_count()
        walls = int(sim.domain.sum(getattr(sim, "n_wall_contacts", 0)))
        pos = self.position(sim)
        if not root:
            return
        to_file = force or now - self.last_file >= self.interval
        if to_file:
            self.last_file = now
        frac = self.fraction(sim, pos)
        self._write(self.line(sim, pos, frac, now, n, ball, walls), frac, force, to_file)

    def left_seconds(self, sim, pos: Position, now: float) -> float:
        """Wall seconds left: the work left (``pos.work_s``, particle-seconds) at the overall rate of work, or
        without it the simulated time to the run's end at the overall rate of simulated time (inf before a
        rate)."""
        if pos.done:
            return 0.0
        wall, simulated = now - self.t0, sim.time - self.t_sim0
        if pos.work_s is not None and self.work_done > 0.0:
            return pos.work_s * wall / self.work_done if wall > 0.0 else math.inf
        togo = max(pos.end_s - sim.time, 0.0)
        if togo == 0.0:
            return 0.0
        return togo * wall / simulated if wall > 0.0 and simulated > 0.0 else math.inf

    def line(self, sim, pos: Position, frac: float, now: float, n: int, ball: int, walls: int) -> str:
        """The text of one progress line."""
        wall = now - self.t0
        steps = sim.steps - self.steps0
        rate = f"{n * steps / wall:.3g}" if wall > 0 and steps > 0 else "?"
        left = self.left_seconds(sim, pos, now)
        eta = "?" if not math.isfinite(left) else duration_text(left)
        bound = "" if pos.exact or pos.done or eta == "?" else "at most "
        text = (f"t = {sim.time:.4g} s ({100 * frac:5.1f}%)  " + (f"{stage_text(sim.time, pos)}  " if pos.label else "")
                + f"particles {n}  contacts {ball + walls} ({walls} with walls)  {rate} particle-steps/s"
                + f"  left {bound}{eta}")
        extra = sim.domain.log_extra()
        return text + ("  " + extra if extra else "")


def stage_text(t: float, pos: Position) -> str:
    """The stage's label with how far into its bound it is: ``stage lift (2 of 3): 40% of at most 3.2 s``."""
    if pos.done or pos.start_s is None or pos.bound_s is None or not math.isfinite(pos.bound_s):
        return pos.label
    length = pos.bound_s - pos.start_s
    if length <= 0.0:
        return pos.label
    part = min(1.0, max(0.0, (t - pos.start_s) / length))
    return f"{pos.label}: {100 * part:.0f}% of at most {length:.3g} s"


def duration_text(seconds: float) -> str:
    """Wall seconds as text: ``42 s``, ``3.2 min``, ``1.5 h``."""
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"
