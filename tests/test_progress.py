"""Progress reports: numbers from a fake clock and a fake run (no timing), a live bar on a terminal, plain
periodic lines without escape codes in a batch log."""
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

    def contact_count(self):
        return 240


class Terminal(io.StringIO):
    def isatty(self):
        return True


def _drive(stream, interval=10.0, seconds=100, dt_wall=1.0):
    """One update per wall second for ``seconds``: 500 steps of 1e-4 s each per second, duration 10 s."""
    clock, sim = FakeClock(), FakeRun()
    p = Progress(10.0, interval, stream, clock=clock)
    p.update(sim)  # the baseline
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
    assert len(lines) == 10 + 1  # one line per 10 s of wall time, and the final one
    # after 20 s: 20 x 500 steps x 100 particles / 20 s = 5e4 particle-steps/s; t = 1 s of 10 s = 10 %;
    # left: 9 s simulated at 0.05 s per wall second = 180 s = 3.0 min
    assert lines[1] == ("t = 1 s ( 10.0%)  particles 100  contacts 240  5e+04 particle-steps/s  left 3.0 min")
    # at the end: 5 s left at 0.05 s per wall second = 100 s
    assert lines[-1].startswith("t = 5 s ( 50.0%)") and lines[-1].endswith("left 1.7 min")


def test_terminal_shows_a_live_bar():
    text = _drive(Terminal(), seconds=4, dt_wall=1.0)
    frames = text.split("\r")[1:]
    assert len(frames) == 4 + 1  # at most two a second: here one per update, and the final one
    assert all(f.startswith("[") and "\x1b[K" in f for f in frames)
    assert re.match(r"\[(#*)(-*)\] t = 0\.2 s \(  2\.0%\)", frames[-1])
    assert text.endswith("\n") and text.count("\n") == 1  # the bar is rewritten in place, ended once


def test_run_reports_to_a_batch_log(tmp_path, base_config):
    base_config["particles"] = [{"radius": 0.01, "density": 2000.0, "position": [0.0, 0.0, 0.05]}]
    base_config["simulation"]["timestep"] = 5e-5
    log = io.StringIO()
    run(Simulation.from_dict(base_config), tmp_path, stream=log)
    last = log.getvalue().splitlines()[-1]
    assert "\x1b" not in log.getvalue()
    assert last.startswith("t = 0.1 s (100.0%)  particles 1  contacts 0") and last.endswith("left 0 s")
