"""Progress reports: numbers from a fake clock and a fake run (no timing), a live bar on a terminal, plain
periodic lines without escape codes in a batch log; the first stretch of steps (compilation) announced and
left out of the rate; wall contacts counted.

Inside a scenario's stages and dumps (the 19 mm repose preset's schedule, a 2-dump field pile, two
segregation buckets, each driven through its own ``progress`` by a fake hook at a constant rate): the percent
rises at every line within a stage, and the time left never grows by more than its printed rounding, also
when a stage ends.

The run log: ``DIR/run.log`` gets every message and progress line (with --quiet too), a resume appends to it
with a line saying so, --fresh starts it over, an error is its last line (one before the run began, a bad
input, leaves it as it was), and a rank other than 0 writes none.
"""
from __future__ import annotations

import io
import re
from pathlib import Path

import pytest

from pardem import cli, log, runlog
from pardem.domain import SerialDomain
from pardem.errors import PardemError
from pardem.runner import Progress, run
from pardem.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "tests" / "data" / "launch.toml"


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
        self.schedule = {}

    def contact_count(self):
        return 240


class Terminal(io.StringIO):
    def isatty(self):
        return True


def _drive(stream, interval=10.0, seconds=100, dt_wall=1.0, schedule=None, first=1.0, hook=None, duration=10.0,
           dt_sim=0.05):
    """One update per wall second for ``seconds``: 500 steps of 1e-4 s each (``dt_sim`` s in all) per second,
    duration 10 s; the first update comes ``first`` wall seconds after the start (the compilation).
    ``hook(sim)`` before each update moves a scenario's schedule on; it returns True when the schedule has
    ended."""
    clock, sim = FakeClock(), FakeRun()
    p = Progress(duration, interval, stream, clock=clock, schedule=schedule)
    p.update(sim)  # the baseline
    clock.t += first - dt_wall
    for _ in range(seconds):
        clock.t += dt_wall
        sim.steps += 500
        sim.time += dt_sim
        if hook is not None and hook(sim):
            break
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
    # of 10 s = 5.5 %; left: 9.45 s of simulated time at 0.5 s per 10 s = 189 s = 3.15 min (printed 3.2);
    # contacts 240 between balls + 12 with walls
    assert lines[2] == ("t = 0.55 s (  5.5%)  particles 100  contacts 252 (12 with walls)  5e+04 particle-steps/s  "
                        "left 3.2 min")
    # at the end: 5 s to go at 4.95 s per 99 s: 100 s left
    assert lines[-1].startswith("t = 5 s ( 50.0%)") and lines[-1].endswith("left 1.7 min")


def test_a_slow_first_stretch_is_not_a_slow_rate():
    """30 s of compilation before the first 500 steps: the rate afterwards is the one of the steps alone."""
    lines = _drive(io.StringIO(), interval=10.0, seconds=40, first=30.0).splitlines()
    assert lines[1].startswith("t = 0.05 s: ready after 30.0 s")
    assert all("5e+04 particle-steps/s" in ln for ln in lines[2:]), lines


LINE = re.compile(r"^t = \S+ s \(\s*([\d.]+)%\)  (.*?)  particles .* left (at most )?([\d.]+) (s|min|h)$")
UNIT = {"s": 1.0, "min": 60.0, "h": 3600.0}


def _parsed(text: str) -> list:
    """(percent, stage text, left in s, the left's printed resolution in s) of every periodic line."""
    out = []
    for ln in text.splitlines()[2:]:
        m = LINE.match(ln)
        assert m, ln
        unit = UNIT[m.group(5)]
        out.append((float(m.group(1)), m.group(2), float(m.group(4)) * unit, (1.0 if unit == 1.0 else 0.1) * unit))
    return out


def _honest(rows: list, stages: tuple) -> None:
    """Within every stage the percent rises at each line; the time left never grows by more than rounding."""
    for stage in stages:
        pct = [r[0] for r in rows if r[1].startswith(stage)]
        assert len(pct) >= 3, (stage, rows)
        assert all(b > a for a, b in zip(pct, pct[1:])), (stage, pct)
    for (_, _, a, res_a), (_, _, b, res_b) in zip(rows, rows[1:]):
        assert b <= a + 0.5 * (res_a + res_b), rows


def _scenario(name, *sets):
    from scenarios.base import Scenario
    return Scenario.from_toml(ROOT / "scenarios" / name, list(sets))


def test_the_repose_stages_progress_inside_each_and_left_never_grows():
    """The 19 mm preset's schedule (settle_time 1.5 s, lift at 0.1 m/s, duration 15 s): the fill at rest at
    1.2 s with its top at 0.25 m, the rim clear at 3.5 s, the cone at rest at 6 s. The fill counts against its
    settle_time, the lift against the rise to one largest diameter over the fill, the runout against the
    duration; at a constant rate the time left (to the duration, at most) only falls."""
    sc = _scenario("repose_19mm.toml")
    sc.setup()

    def hook(sim):
        sch = sim.schedule
        if not sch:
            sch.update(stage="fill", stage_start=0.0, largest_diameter_m=0.019)
        if sch["stage"] == "fill" and sim.time >= 1.2 - 1e-9:
            sch.update(stage="lift", stage_start=sim.time, lift_start=sim.time, fill_top_m=0.25)
        elif sch["stage"] == "lift" and sim.time >= 3.5 - 1e-9:
            sch.update(stage="runout", stage_start=sim.time)
        elif sch["stage"] == "runout" and sim.time >= 6.0 - 1e-9:
            sch["stage"] = "done"
            return True
        return False

    text = _drive(io.StringIO(), interval=1.0, seconds=130, schedule=sc.progress, hook=hook, duration=15.0)
    rows = _parsed(text)
    _honest(rows, ("stage fill (1 of 3)", "stage lift (2 of 3)", "stage runout (3 of 3)"))
    stages = {r[1].split(":")[0]: r[1] for r in rows}
    assert stages["stage fill (1 of 3)"].endswith("of at most 1.5 s")
    assert stages["stage lift (2 of 3)"].endswith("of at most 2.69 s")  # (0.25 + 0.019 - 0) m at 0.1 m/s
    assert stages["stage runout (3 of 3)"].endswith("of at most 11.5 s")  # to the duration
    # the percent is simulated time over the duration: 1.15 s of 15 s in the fill
    assert [r[0] for r in rows if r[1].startswith("stage fill")][-1] == pytest.approx(100 * 1.15 / 15, abs=0.05)
    assert "at most" in text.splitlines()[3] and text.splitlines()[-1].startswith("t = 6 s (100.0%)  done")


def test_field_dumps_progress_inside_each_and_left_never_grows():
    """Two dumps of at most 6 s (field.max_interval): the first at rest at 2.5 s, the second at 5 s. Each dump
    counts against its max_interval; the end moves from 12 s to 8.5 s when the second starts early, so the time
    left falls there too."""
    sc = _scenario("field_dump.toml", "field.dumps=2", "field.max_interval=6.0", "field.min_interval=0.8",
                   "simulation.duration=20.0", "psd.max_particles=1000")

    def hook(sim):
        sch = sim.schedule
        if not sch:
            sch.update(next_dump=2, dumps=[{"start_s": 0.0}])
        if sch["next_dump"] == 2 and sim.time >= 2.5 - 1e-9:
            sch.update(next_dump=3, dumps=sch["dumps"] + [{"start_s": sim.time}])
        elif sch["next_dump"] == 3 and sim.time >= 5.0 - 1e-9:
            sch["done"] = True
            return True
        return False

    text = _drive(io.StringIO(), interval=1.0, seconds=110, schedule=sc.progress, hook=hook, duration=20.0)
    rows = _parsed(text)
    _honest(rows, ("dump 1 of 2", "dump 2 of 2, settling"))
    assert all(r[1].endswith("of at most 6 s") for r in rows if r[1].startswith("dump"))
    first = [r for r in rows if r[1].startswith("dump 1")]
    assert first[0][0] == pytest.approx(100 * 0.1 / 12.0, abs=0.05)  # 0.1 s of at most 12 s
    assert text.splitlines()[-1].startswith("t = 5 s (100.0%)  done")


def test_a_growing_pile_counts_the_dumps_to_come_in_the_time_left():
    """Four dumps of 2 s each (every one runs its max_interval), each adding 100 particles, at a cost of 10
    particle-seconds of simulation per wall second: the run takes sum_k 2 s x 100 k / 10 = 200 wall s. The
    time left counts the pile to come (dump_progress's work), so at every line it is the true time left within
    one line's work; by simulated time alone, at the rate of the first dump, it would say 80 s at the start."""
    from scenarios.base import dump_progress
    clock, sim = FakeClock(), FakeRun()
    sim.n_particles = 100
    sim.schedule.update(next_dump=2, dumps=[{"start_s": 0.0, "particles": 100}])
    p = Progress(20.0, 1.0, io.StringIO(), clock=clock,
                 schedule=lambda s: dump_progress(s, 4, s.schedule["dumps"][-1]["start_s"], 2.0, True))
    p.update(sim)
    wall, checked = 0.0, 0
    while True:
        clock.t += 1.0
        wall += 1.0
        sim.steps += 100
        sim.time += 10.0 / sim.n_particles
        k = sim.schedule["next_dump"] - 1
        if sim.time >= 2.0 * k - 1e-9:
            if k == 4:
                break
            sim.schedule["next_dump"] += 1
            sim.schedule["dumps"].append({"start_s": sim.time, "particles": 100})
            sim.n_particles += 100
        p.update(sim)
        if not p.warm or p.work_done == 0.0:
            continue
        left = p.left_seconds(sim, p.position(sim), clock.t)
        assert left == pytest.approx(200.0 - wall, abs=3.0), (sim.time, left, 200.0 - wall)
        checked += 1
    assert wall == pytest.approx(200.0, abs=2.0) and checked > 150


def test_segregation_buckets_progress_inside_each_and_left_never_grows():
    """Two buckets of at most 5 s (segregation.max_interval), the first at rest at 2 s; after the last the pile
    settles within the duration (60 s) only, so the run's end stays the duration and the time left says at
    most."""
    sc = _scenario("segregation.toml", "segregation.dumps=2", "simulation.duration=60.0", "psd.max_particles=1000")

    def hook(sim):
        sch = sim.schedule
        if not sch:
            sch.update(next_dump=2, last_dump_time=0.0)
        if sch["next_dump"] == 2 and sim.time >= 2.0 - 1e-9:
            sch.update(next_dump=3, last_dump_time=sim.time)
        elif sch["next_dump"] == 3 and sim.time >= 4.5 - 1e-9:
            sch["done"] = True
            return True
        return False

    text = _drive(io.StringIO(), interval=1.0, seconds=100, schedule=sc.progress, hook=hook, duration=60.0,
                  dt_sim=0.2)
    rows = _parsed(text)
    _honest(rows, ("dump 1 of 2", "dump 2 of 2, settling"))
    assert all(r[1].endswith("of at most 5 s") for r in rows if r[1].startswith("dump 1"))
    assert all(r[1].endswith("of at most 58 s") for r in rows if r[1].startswith("dump 2"))
    assert rows[0][0] == pytest.approx(100 * 0.4 / 60.0, abs=0.05) and "left at most" in text.splitlines()[2]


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
    stream = io.StringIO()
    run(Simulation.from_dict(base_config), tmp_path, stream=stream)
    last = stream.getvalue().splitlines()[-1]
    assert "\x1b" not in stream.getvalue()
    assert last.startswith("t = 0.1 s (100.0%)  particles 1  contacts 0 (0 with walls)") and last.endswith("left 0 s")
    assert last in (tmp_path / "run.log").read_text().splitlines()


def _run(out, *extra) -> int:
    return cli.main(["run", str(SAMPLE), "--out", str(out), "--quiet", *extra])


def test_run_log_keeps_every_line_and_a_resume_appends(tmp_path, capsys):
    out = tmp_path / "out"
    assert _run(out, "--set", "simulation.duration=0.05") == 0
    printed = capsys.readouterr().out
    text = (out / "run.log").read_text()
    lines = text.splitlines()
    assert lines[0].startswith("=== pardem ") and "UTC" in lines[0] and "1 rank(s)" in lines[0]
    # --quiet: the terminal has the summary alone, the log every line
    assert "building the run" in text and "building the run" not in printed
    assert "pardem: a new run, to t = 0.05 s at most" in lines
    assert any(re.match(r"t = 0\.05\d* s \(100\.0%\)", ln) for ln in lines) and "t = 0 s: compiling" in text
    assert lines[-1] == printed.strip() and lines[-1].startswith("pardem: 1 particles")
    # a longer duration resumes the run: its lines are appended, the first one saying from where it goes on
    assert _run(out, "--set", "simulation.duration=0.08") == 0
    again = (out / "run.log").read_text()
    assert again.startswith(text)
    later = again[len(text):].splitlines()
    assert later[0].startswith("=== pardem ")
    assert any(ln.startswith("pardem: resuming") for ln in later)
    assert any(re.match(r"pardem: the run resumes from its checkpoint at t = 0\.05\d* s \(step \d+\), session 2 ", ln)
               for ln in later), later
    assert any(re.match(r"t = 0\.08\d* s \(100\.0%\)", ln) for ln in later)
    # --fresh deletes the run, its log with it
    assert _run(out, "--set", "simulation.duration=0.05", "--fresh") == 0
    fresh = (out / "run.log").read_text()
    assert fresh.count("=== pardem ") == 1 and "resumes" not in fresh and "t = 0.08 s" not in fresh
    assert "pardem: a new run" in fresh


def test_run_log_ends_with_the_error_and_only_rank_0_writes(tmp_path):
    class OtherRank:
        is_root, size = False, 2

    with runlog.run_log(tmp_path / "r1", OtherRank()) as h:
        assert h is None
        log.info("pardem: rank 1 says this too")
    assert not (tmp_path / "r1").exists()
    with pytest.raises(PardemError):
        with runlog.run_log(tmp_path) as outer, runlog.run_log(tmp_path) as inner:
            assert inner is outer  # a run inside a command shares the command's log
            log.info("pardem: inside")
            inner.begin("pardem: a new run")
            raise PardemError("walls.0.normal: zero length")
    lines = (tmp_path / "run.log").read_text().splitlines()
    assert lines[1:] == ["pardem: inside", "pardem: a new run", "pardem: error: walls.0.normal: zero length"]
    log.info("pardem: after")  # the log is closed
    assert "after" not in (tmp_path / "run.log").read_text()
    # a failure before the run began (a bad input, a refused resume) leaves the log as it was, and no new log
    before = (tmp_path / "run.log").read_bytes()
    for folder in (tmp_path, tmp_path / "new"):
        with pytest.raises(PardemError), runlog.run_log(folder):
            log.info("pardem: resuming the run")
            raise PardemError("contact.friction: differs from the checkpoint being resumed")
    assert (tmp_path / "run.log").read_bytes() == before and not (tmp_path / "new" / "run.log").exists()
