"""Progress reports: numbers from a fake clock and a fake run (no timing), a live bar on a terminal, plain
periodic lines without escape codes in a batch log; the first stretch of steps (compilation) announced and
left out of the rate; a scenario's own schedule instead of the duration bound; wall contacts counted."""
from __future__ import annotations

import io
import re

from pardem.domain import SerialDomain
from pardem.runner import Progress, run
from pardem.simulation import Simulation


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class FakeRun:
    domain = SerialDomain()
    n_particles = 100

    def __init__(self):
        self.steps = 0
        self.time = 0.0
        self.n_wall_contacts = 12

    def contact_count(self):
        return 240


class Terminal(io.StringIO):
    def isatty(self):
        return True


def _drive(stream, interval=10.0, seconds=100, dt_wall=1.0, schedule=None, first=1.0):
    """One update per wall second for ``seconds``: 500 steps of 1e-4 s each per second, duration 10 s; the first
    update comes ``first`` wall seconds after the start (the compilation)."""
    clock, sim = FakeClock(), FakeRun()
    p = Progress(10.0, interval, stream, clock=clock, schedule=schedule)
    p.update(sim)  # the baseline
    clock.t += first - dt_wall
    for _ in range(seconds):
        clock.t += dt_wall
        sim.steps += 500
        sim.time += 0.05
        p.update(sim)
    p.update(sim, force=True)
    return stream.getvalue()


def test_batch_log_lines_are_periodic_and_plain():
    text = _drive(io.StringIO(), interval=10.0, seconds=100)
    lines = text.splitlines()
    assert "\x1b" not in text and "\r" not in text
    # the start, the end of the first stretch, one line per 10 s of wall time after it, and the final one
    assert len(lines) == 1 + 1 + 9 + 1
    assert lines[0].startswith("t = 0 s: compiling the kernels")
    assert lines[1] == "t = 0.05 s: ready after 1.0 s (compilation and set-up); measuring the rate"
    # 10 s after the first stretch: 10 x 500 steps x 100 particles / 10 s = 5e4 particle-steps/s; t = 0.55 s
    # of 10 s = 5.5 %; left: 94.5 % at (5.5 - 0.5) % per 10 s = 189 s = 3.15 min (printed 3.2); contacts 240
    # between balls + 12 with walls
    assert lines[2] == ("t = 0.55 s (  5.5%)  particles 100  contacts 252 (12 with walls)  5e+04 particle-steps/s  "
                        "left 3.2 min")
    # at the end: 50 % at 49.5 % per 99 s: 100 s left
    assert lines[-1].startswith("t = 5 s ( 50.0%)") and lines[-1].endswith("left 1.7 min")


def test_a_slow_first_stretch_is_not_a_slow_rate():
    """30 s of compilation before the first 500 steps: the rate afterwards is the one of the steps alone."""
    lines = _drive(io.StringIO(), interval=10.0, seconds=40, first=30.0).splitlines()
    assert lines[1].startswith("t = 0.05 s: ready after 30.0 s")
    assert all("5e+04 particle-steps/s" in ln for ln in lines[2:]), lines


def test_a_scenario_schedule_replaces_the_duration_bound():
    """A scenario whose duration is only a bound: the progress follows its stages, no time left is invented."""
    def stage(sim):
        return (None, "stage fill (1 of 3)") if sim.time < 1.0 else (2 / 3, "stage runout (3 of 3)")
    lines = _drive(io.StringIO(), interval=10.0, seconds=40, schedule=stage).splitlines()
    early = [ln for ln in lines if ln.startswith("t = 0.55 s")][0]
    assert "stage fill (1 of 3)" in early and "%" not in early and "left" not in early
    assert "( 66.7%)  stage runout (3 of 3)" in lines[-1] and "left" in lines[-1]


def test_terminal_shows_a_live_bar():
    text = _drive(Terminal(), seconds=4, dt_wall=1.0)
    frames = text.split("\r")[1:]
    assert len(frames) == 2 + 3 + 1  # start and first stretch, one per update after it, and the final one
    assert all(f.startswith("[") and "\x1b[K" in f for f in frames)
    assert re.match(r"\[(#*)(-*)\] t = 0\.2 s \(  2\.0%\)", frames[-1])
    # the bar is rewritten in place; the start and ready lines end, then the bar ends once
    assert text.endswith("\n") and text.count("\n") == 3


def test_run_reports_to_a_batch_log(tmp_path, base_config):
    base_config["particles"] = [{"radius": 0.01, "density": 2000.0, "position": [0.0, 0.0, 0.05]}]
    base_config["simulation"]["timestep"] = 5e-5
    log = io.StringIO()
    run(Simulation.from_dict(base_config), tmp_path, stream=log)
    last = log.getvalue().splitlines()[-1]
    assert "\x1b" not in log.getvalue()
    assert last.startswith("t = 0.1 s (100.0%)  particles 1  contacts 0 (0 with walls)") and last.endswith("left 0 s")
