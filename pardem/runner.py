"""Running a simulation to its duration with output and progress reports."""
from __future__ import annotations

import math
import os
import signal
import threading
import time as _time
from pathlib import Path

import numpy as np

from . import log, runlog
from .output import SnapshotWriter, resume_series, write_config, write_final
from .progress import Position, Progress  # noqa: F401  (pardem.runner.Progress, as before)


def run(sim, out_dir, progress: bool = True, stream=None, hook=None, hook_every: int = 50, fresh: bool = False,
        schedule=None) -> dict:
    """Run ``sim`` to ``simulation.duration``, writing snapshots every ``output.interval``, checkpoints every
    ``output.checkpoint_every_steps`` steps or ``output.checkpoint_every_minutes`` of wall time (and at the start
    and the end), and the final state. Returns a summary dict (particles, steps and wall_seconds of this call,
    step, time, wall_seconds_total (all calls of the run), sessions (every call of the run that stepped it: its
    ranks, the time and step it went from and to, its wall time; :func:`_sessions_before`), contacts
    (ball-ball), wall_contacts, stopped_early, interrupted, resumed, complete).

    A simulation from :func:`pardem.checkpoint.resume` (``sim.restart`` set) continues the saved run: snapshots
    after the checkpoint are dropped and the series goes on from the next one, so it has no duplicates or gaps.
    A finished run is ``complete`` (nothing is run) unless ``simulation.duration`` grew; one that its hook
    ended stays complete whatever the duration.

    ``hook(sim)`` is called at every step number that is a multiple of ``hook_every`` (so the same steps on a
    resumed run); a scenario uses it to move walls, insert particles or end the run: a true return value stops
    the run there (the final state is still written). Everything a hook needs to go on after a restart must be
    in ``sim.schedule`` (JSON) and its random numbers must come from ``sim.rng``.

    SIGTERM (sent by batch systems before the time limit) and SIGINT stop the run at the next multiple of
    ``hook_every`` steps with a checkpoint; ``summary["interrupted"]`` is then the signal's number.

    The run folder is locked for the whole call (:mod:`pardem.lock`): a second run into it is refused. A new
    simulation (``sim.restart`` unset) is refused when ``out_dir`` already holds a run, as ``pardem run``
    refuses it: continue that run with ``pardem.resume(out_dir, scenario)``, or pass ``fresh=True`` to delete
    it first (after ``sim`` was built, so a bad scenario never costs the old run). ``schedule(sim)``: where the
    scenario's schedule stands, a :class:`pardem.progress.Position`, for the progress line.

    ``DIR/run.log`` gets the progress lines (``progress`` False: there only) and every message of the call,
    appended to (:func:`pardem.runlog.run_log`): a resumed run adds a line saying from where it goes on.

    Writing the folder fails (no space left on device, a read-only file system): :class:`RunIOError` (exit
    status 74 on the command line) with one line naming the file and the last intact checkpoint; the folder
    resumes once the cause is gone."""
    from . import checkpoint
    from .lock import DomainLock, check_out_dir

    dom = sim.domain
    out_dir = check_out_dir(out_dir, "out_dir")
    with DomainLock(out_dir, dom, "out_dir"), runlog.run_log(out_dir, dom) as run_log:
        if sim.restart is None:
            _claim(out_dir, dom, fresh)
        last = {"time": None if sim.restart is None else sim.restart["time"]}
        try:
            return _run(sim, out_dir, progress, stream, hook, hook_every, schedule, last, run_log)
        except OSError as e:
            raise _io_error(e, out_dir, last["time"]) from None


def resume(out_dir, scenario, overrides=(), domain=None):
    """The Simulation continuing the run in ``out_dir`` (``pardem run SCENARIO --out out_dir`` without
    ``--fresh`` does the same), or None when the folder holds no checkpoint. ``scenario``: the scenario file;
    it must match the saved run but for ``simulation.duration``, ``output.*`` and ``decomposition.*``."""
    from . import checkpoint
    from . import config as cfgmod
    cfgmod.load_plugins()
    path = Path(scenario)
    cfg = cfgmod.validate(cfgmod.apply_overrides(cfgmod.load_toml(path), list(overrides)), path.parent)
    return checkpoint.open_run(out_dir, cfg, domain)


def _claim(out_dir: Path, dom, fresh: bool) -> None:
    """A new run may write into ``out_dir``: it holds no run, or ``fresh`` deletes it (root; collective)."""
    from . import checkpoint
    held = None
    if dom.is_root:
        if checkpoint.has_checkpoint(out_dir) or checkpoint.holds_output(out_dir):
            held = "fresh" if fresh else "refuse"
    held = dom.bcast(held) if dom.size > 1 else held
    if held == "refuse":
        from .errors import PardemError
        raise PardemError(f"{out_dir} holds a run already; continue it (pardem run with the same scenario, or "
                          f"sim = pardem.resume({str(out_dir)!r}, scenario) in Python) or start over (--fresh, "
                          "fresh=True)")
    if held == "fresh" and dom.is_root:
        checkpoint.clear_run(out_dir)
    dom.barrier()


def _io_error(e: OSError, out_dir: Path, ck_time):
    """The one line of a failed write: the file, the reason, the checkpoint that is intact."""
    import re
    from .errors import RunIOError, os_reason
    name = e.filename
    if not name:
        m = re.search(r"name = '([^']+)'", str(e))
        name = m.group(1) if m else out_dir
    where = Path(name)
    where = where.name if where.parent == out_dir else where
    intact = (f"the last checkpoint at t = {ck_time:.6g} s is intact; the same command resumes once the cause "
              "is gone" if ck_time is not None else "no checkpoint was written yet")
    return RunIOError(f"{out_dir}/{where}: {os_reason(e)}; {intact}" if where != out_dir else
                      f"{out_dir}: {os_reason(e)}; {intact}")


def _run(sim, out_dir, progress, stream, hook, hook_every, schedule, last, run_log) -> dict:
    session = _Session(sim, out_dir, hook, hook_every, last)
    if session.done_before():
        return session.result()
    if run_log is not None:
        run_log.begin(session.start_text())
    session.open_output(progress, stream, schedule, run_log)
    with _Signals() as signals:
        session.signals = signals
        if sim.restart is None:
            session.save()
        session.prog.update(sim)
        if not session.advance():  # stopped by a signal, after a checkpoint
            return session.result()
        session.prog.update(sim, force=True)
        session.write_final()
        session.save(finished=True)
    return session.result()


class _Session:
    """One call of :func:`run`: its clock and summary, the snapshot series it extends and the checkpoints it
    writes. ``last["time"]`` is the time of the last checkpoint written (for :func:`_io_error`)."""

    def __init__(self, sim, out_dir, hook, hook_every, last):
        self.sim = sim
        self.dom = sim.domain
        self.out_dir = out_dir
        self.hook = hook
        self.hook_every = hook_every
        self.last = last
        self.out = sim.cfg["output"]
        restart = self.restart = sim.restart
        self.duration = sim.cfg["simulation"]["duration"]
        self.interval = self.out["interval"] or (restart or {}).get("interval") or self.duration / 100.0
        self.t_wall = _time.perf_counter()
        self.steps0 = sim.steps
        self.summary = {"stopped_early": False, "interrupted": None, "complete": False,
                        "resumed": None if restart is None else (restart["time"], restart["steps"])}
        self.wall_before = float((restart or {}).get("wall_seconds", 0.0))
        self.before = _sessions_before(restart)
        self.time0 = sim.time
        self.writer = None
        self.signals = None

    def sessions(self):
        """The sessions of the run so far, this one last (:func:`_sessions_before`)."""
        sim = self.sim
        return self.before + [{"ranks": self.dom.size, "from_time_s": self.time0, "from_step": self.steps0,
                               "to_time_s": sim.time, "to_step": sim.steps,
                               "wall_seconds": _time.perf_counter() - self.t_wall}]

    def result(self) -> dict:
        sim = self.sim
        wall = _time.perf_counter() - self.t_wall
        return dict(self.summary, particles=sim.n_particles, steps=sim.steps - self.steps0, step=sim.steps,
                    time=sim.time, wall_seconds=wall, wall_seconds_total=self.wall_before + wall,
                    contacts=sim.contact_count(), wall_contacts=int(self.dom.sum(sim.n_wall_contacts)),
                    sessions=self.before if self.summary["complete"] else self.sessions())

    def done_before(self) -> bool:
        """The resumed run has nothing left to do (a run its hook ended is not extended by a longer duration):
        the summary says so, and the files are left as they are."""
        restart = self.restart
        if restart is not None and restart.get("finished") and (self.duration <= restart["duration"] * (1 + 1e-12)
                                                                or restart.get("stopped_early")):
            self.summary.update(complete=True, stopped_early=bool(restart.get("stopped_early")))
            return True
        return False

    def start_text(self) -> str:
        """The run log's line at the start of this call: a new run, or where the resumed one goes on from."""
        r = self.restart
        if r is None:
            return f"pardem: a new run, to t = {self.duration:.6g} s at most"
        return (f"pardem: the run resumes from its checkpoint at t = {r['time']:.6g} s (step {r['steps']}), "
                f"session {len(self.before) + 1} of the run, to t = {self.duration:.6g} s at most")

    def open_output(self, progress, stream, schedule, run_log=None) -> None:
        """The resolved scenario and the snapshot series (new, or resumed after the checkpoint) on the root; the
        next snapshot's number, the progress line and the checkpoint clocks."""
        sim, dom, restart, interval = self.sim, self.dom, self.restart, self.interval
        if dom.is_root:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            write_config(self.out_dir, sim.cfg)
        if dom.is_root:  # a resumed series keeps the snapshots that precede the checkpoint (docs/output.md)
            self.writer = (SnapshotWriter(self.out_dir, sim.walls) if restart is None
                           else resume_series(self.out_dir, sim.walls, restart, log=log.warning))
        if restart is None or (restart["steps"] == 0 and restart.get("snapshots") == 0):
            # the t = 0 snapshot comes after the first checkpoint, as every snapshot of a checkpoint's step
            self.next_snapshot = 0
        elif restart.get("interval") == interval:
            self.next_snapshot = restart["next_snapshot"]
        else:
            self.next_snapshot = int(math.floor(sim.time / interval + 1e-3)) + 1
        self.prog = Progress(self.duration, self.out["progress_interval"], stream, enabled=progress,
                             schedule=schedule, logfile=run_log, logged=True)
        self.every_steps = self.out["checkpoint_every_steps"]
        self.every_s = 60.0 * self.out["checkpoint_every_minutes"]
        self.last_ck = [sim.steps, _time.perf_counter()]

    def snapshot(self) -> None:
        sim = self.sim
        g = sim.gathered()
        if self.dom.is_root:
            _room(self.out_dir / "snapshots.h5", g)
            self.writer.write(g, sim.time, sim.steps, sim.walls)

    def save(self, finished=False) -> None:
        from . import checkpoint
        sim = self.sim
        if self.dom.is_root:
            self.writer.sync()  # the snapshots the checkpoint counts on are on disk before it is
        checkpoint.save(sim, self.out_dir, {"next_snapshot": self.next_snapshot,
                                            "snapshots": self.writer.rows if self.writer else None,
                                            "interval": self.interval, "duration": self.duration,
                                            "finished": finished, "stopped_early": self.summary["stopped_early"],
                                            "wall_seconds": self.wall_before + _time.perf_counter() - self.t_wall,
                                            "sessions": self.sessions()})
        self.last_ck[:] = [sim.steps, _time.perf_counter()]
        self.last["time"] = sim.time

    def every(self, s) -> None:
        """Called every ``hook_every`` steps: progress, the hook, a checkpoint when due; raises :class:`_Stop`
        when the hook ends the run or a signal arrived (on any rank)."""
        self.prog.update(s)
        if self.hook is not None and s.steps % self.hook_every == 0 and self.hook(s):
            self.summary["stopped_early"] = True
            raise _Stop
        by_steps = self.every_steps > 0 and s.steps - self.last_ck[0] >= self.every_steps
        by_time = self.every_s > 0 and _time.perf_counter() - self.last_ck[1] >= self.every_s
        flags = self.dom.sum(np.array([float(by_time), float(self.signals.got is not None)]))
        if flags[1] > 0:  # a signal on any rank stops every rank
            self.summary["interrupted"] = int(self.dom.max(self.signals.got or 0))
            self.save()
            raise _Stop
        if (by_steps or flags[0] > 0) and s.time < self.duration - 1e-3 * s.dt:  # at the end: the final one
            self.save()

    def advance(self) -> bool:
        """Step to the duration (or until the hook ends the run), a snapshot every ``interval``; False when a
        signal stopped the run (after its checkpoint)."""
        sim, interval = self.sim, self.interval
        while sim.time < self.duration - 1e-3 * sim.dt:
            t_next = min(self.next_snapshot * interval, self.duration)
            try:
                sim.run_to(t_next, callback=self.every, every=self.hook_every)
            except _Stop:
                pass
            if self.summary["interrupted"]:
                self.prog.update(sim, force=True)
                return False
            if sim.time >= self.next_snapshot * interval - 1e-3 * sim.dt or self.summary["stopped_early"]:
                self.snapshot()
                self.next_snapshot = int(math.floor(sim.time / interval + 1e-3)) + 1
            if self.summary["stopped_early"]:
                break
        return True

    def write_final(self) -> None:
        """The final state with the contact history (``final.h5``; root)."""
        from . import checkpoint
        sim = self.sim
        g = sim.gathered()
        keys, hist = checkpoint.gathered_history(sim)
        if self.dom.is_root:
            _room(self.out_dir / "final.h5", g, hist)
            write_final(self.out_dir, g, sim.time, sim.steps, sim.walls, keys, hist)


def _sessions_before(restart) -> list:
    """The sessions of a run before this call, from its checkpoint: each ``{ranks, from_time_s, from_step,
    to_time_s, to_step, wall_seconds}`` up to the checkpoint it saved last (a session killed after it lost the
    rest, which the next session runs again). A checkpoint of a version that did not keep them stands for one
    session of unknown ranks, from the start to the checkpoint, with the run's wall time until then."""
    if restart is None:
        return []
    if "sessions" in restart:
        return [dict(s) for s in restart["sessions"]]
    if restart["steps"] == 0:
        return []
    return [{"ranks": None, "from_time_s": 0.0, "from_step": 0, "to_time_s": restart["time"],
             "to_step": restart["steps"], "wall_seconds": float(restart.get("wall_seconds", 0.0))}]


#: room kept free on the run folder's file system beyond a write's own bytes (HDF5 metadata, B-tree growth)
ROOM_MARGIN = 256 * 1024


def _room(path: Path, state, *arrays) -> None:
    """Raise ENOSPC before an HDF5 write that the file system has no room for: HDF5 meeting a full disk in the
    middle of a write can leave the library in a state that crashes the process. The estimate is twice the
    bytes of the state's arrays (and of ``arrays``) plus :data:`ROOM_MARGIN`."""
    import errno
    import shutil
    need = ROOM_MARGIN + 2 * (sum(a.nbytes for a in state.arrays().values()) + sum(a.nbytes for a in arrays))
    try:
        free = shutil.disk_usage(path.parent).free
    except OSError:
        return
    if free < need:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))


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
