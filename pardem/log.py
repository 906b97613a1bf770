"""pardem's messages through :mod:`logging`: the ``pardem`` logger and its command-line set-up.

Levels: ``RESULT`` (25, between INFO and WARNING) for a command's closing summary and the notice that a run
resumes from its checkpoint, ``INFO`` for what a run
reports on the way (resuming, rebalances), ``WARNING`` for what the
user should look at (a damaged checkpoint set aside, a reduced scenario), ``ERROR`` for the line a failing
command ends with; ``DEBUG`` for detail. INFO and below go to standard output, WARNING and above to standard
error, each message as one line (messages carry their own ``pardem: `` prefix).

Rank filtering: under MPI only rank 0 prints, since every rank computes the same messages; a record logged
with ``extra={"all_ranks": True}`` (an error met by one rank only) is printed by whichever rank logs it. The
rank is read from the MPI launcher's environment, so logging never initialises MPI.

``pardem run --quiet`` shows RESULT and above on the terminal (no progress bar, no INFO lines; the closing
summary, the warnings and the errors stay); a Python caller can use
``logging.getLogger("pardem").setLevel(...)`` or its own handlers as with any library (:func:`configure` is
called with the defaults on first use when the logger has no handler).

The run's log file. :func:`run_log` appends every message (INFO and above, ``--quiet`` or not) and every
progress line of a run to ``DIR/run.log`` while it is open, on rank 0 only; each opening of it starts with a
line naming the version, the date, the host, the ranks and the command, so that the sittings of a resumed
run follow each other in one file. An error that ends the command is its last line.
"""
from __future__ import annotations

import contextlib
import logging
import os
import socket
import sys
import time
from pathlib import Path

NAME = "pardem"
#: the level of a command's closing summary: shown with --quiet, sent to standard output
RESULT = 25
logging.addLevelName(RESULT, "RESULT")
#: environment variables holding this process's rank, per MPI launcher (MPICH hydra, Open MPI, PMIx, Slurm)
RANK_VARS = ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK", "SLURM_PROCID")
#: the run's log file in its folder (:func:`run_log`)
RUN_LOG = "run.log"


def launch_rank() -> int:
    """This process's MPI rank as the launcher set it (0 when not launched by MPI)."""
    from_env = [os.environ[v] for v in RANK_VARS if v in os.environ]
    try:
        return int(from_env[0]) if from_env else 0
    except ValueError:
        return 0


class RankFilter(logging.Filter):
    """Passes the records of rank 0, and those marked ``all_ranks`` on any rank."""

    def __init__(self, rank: int):
        super().__init__()
        self.rank = rank

    def filter(self, record) -> bool:
        return self.rank == 0 or bool(getattr(record, "all_ranks", False))


class StdStreams(logging.Handler):
    """INFO and below to ``sys.stdout``, WARNING and above to ``sys.stderr``, looked up at each record (so a
    test's captured streams, or a redirected stdout, get the messages)."""

    def emit(self, record) -> None:
        stream = sys.stderr if record.levelno >= logging.WARNING else sys.stdout
        try:
            stream.write(self.format(record) + "\n")
            stream.flush()
        except BrokenPipeError:
            raise
        except Exception:  # a closed stream must not end the run
            self.handleError(record)


_handler: StdStreams | None = None


def configure(quiet: bool = False, rank: int | None = None) -> logging.Logger:
    """Set up the ``pardem`` logger for the command line: level INFO, one :class:`StdStreams` handler with
    the rank filter, showing RESULT and above when ``quiet`` (a run's log file still gets INFO). Safe to call
    again (the handler is replaced)."""
    global _handler
    logger = logging.getLogger(NAME)
    if _handler is not None:
        logger.removeHandler(_handler)
    _handler = StdStreams()
    _handler.setFormatter(logging.Formatter("%(message)s"))
    _handler.addFilter(RankFilter(launch_rank() if rank is None else rank))
    _handler.setLevel(RESULT if quiet else logging.INFO)
    logger.addHandler(_handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False
    return logger


def get() -> logging.Logger:
    """The ``pardem`` logger, with the default set-up if nobody configured one."""
    logger = logging.getLogger(NAME)
    if not logger.handlers:
        configure()
    return logger


def info(msg: str) -> None:
    get().info(msg)


def result(msg: str) -> None:
    get().log(RESULT, msg)


def warning(msg: str) -> None:
    get().warning(msg)


def enabled(level: int = logging.INFO) -> bool:
    """Whether a message of ``level`` reaches the terminal."""
    return get().isEnabledFor(level) and (_handler is None or level >= _handler.level)


def duration_text(seconds: float) -> str:
    """Wall seconds as text: ``42 s``, ``3.2 min``, ``1.5 h``."""
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


class RunLog(logging.Handler):
    """``DIR/run.log``, appended to: the ``pardem`` logger's messages (:meth:`emit`) and the progress lines
    (:meth:`line`). A write that fails (a full disk) is dropped: the log never ends a run."""

    def __init__(self, path: Path):
        super().__init__(logging.INFO)
        self.path = path
        self.depth = 0
        #: the run began in this opening (:meth:`begin`); before, a failure leaves the file as it was
        self.started = False
        self.setFormatter(logging.Formatter("%(message)s"))
        path.parent.mkdir(parents=True, exist_ok=True)
        self.file = open(path, "a", encoding="utf-8")
        self.size0 = self.file.tell()

    def begin(self, text: str) -> None:
        """The line that the run starts (or goes on) with; from here on a failure is logged."""
        self.started = True
        self.line(text)

    def undo(self) -> None:
        """Leave the file as the opening found it: a command that failed before its run began writes nothing."""
        try:
            self.file.truncate(self.size0)
        except (OSError, ValueError):
            pass

    def line(self, text: str) -> None:
        try:
            self.file.write(text + "\n")
            self.file.flush()
        except (OSError, ValueError):
            pass

    def emit(self, record) -> None:
        self.line(self.format(record))

    def start(self, ranks: int) -> None:
        """The line that opens a sitting: version, date (UTC), host, ranks and the command."""
        from .version import __version__
        stamp = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())
        command = " ".join(["pardem"] + sys.argv[1:]) if Path(sys.argv[0]).name in ("pardem", "__main__.py") \
            else " ".join(sys.argv)
        self.line(f"=== pardem {__version__}, {stamp} UTC, {socket.gethostname()}, {ranks} rank(s): {command}")

    def restart(self, ranks: int) -> None:
        """Empty the file (``--fresh`` deletes the run it logged) and open it again with its first line."""
        try:
            self.file.seek(0)
            self.file.truncate()
        except (OSError, ValueError):
            pass
        self.size0 = 0
        self.start(ranks)

    def close(self) -> None:
        try:
            self.file.close()
        finally:
            super().close()


#: the run logs open in this process, by resolved path (:func:`run_log` may be entered again for the same run)
_run_logs: dict[Path, RunLog] = {}


@contextlib.contextmanager
def run_log(folder, domain=None, started: bool = False):
    """While open, every message of the ``pardem`` logger and the progress lines (the handler yielded, its
    ``line``) go to ``folder/run.log`` too, appended to; on the root rank only (``domain``: the run's, None: one
    process), None elsewhere. Entered again for the same folder (the command line around
    :func:`pardem.runner.run`), the open file is shared. An exception that leaves the outermost opening after
    the run began (:meth:`RunLog.begin`, or ``started``) is written as its last line, ``pardem: error: ...``;
    one before (a bad input, a refused resume) leaves the file as it was, and deletes a log it created, so
    that a refused command writes nothing into the folder."""
    if domain is not None and not domain.is_root:
        yield None
        return
    path = Path(folder) / RUN_LOG
    key = path.resolve()
    h = _run_logs.get(key)
    created = h is None and not path.exists()
    if h is None:
        h = _run_logs[key] = RunLog(path)
        h.start(domain.size if domain is not None else 1)
        h.started = started
        get().addHandler(h)
    h.depth += 1
    try:
        yield h
    except BaseException as e:
        if h.depth == 1:
            if h.started:
                h.line(error_text(e))
            else:
                h.undo()
                if created:
                    _close(key)
                    path.unlink(missing_ok=True)
        raise
    finally:
        h.depth -= 1
        if h.depth == 0:
            _close(key)


def _close(key: Path) -> None:
    h = _run_logs.pop(key, None)
    if h is not None:
        get().removeHandler(h)
        h.close()


def error_text(e: BaseException) -> str:
    """The last line of a run log that an exception ended."""
    from .errors import PardemError
    if isinstance(e, KeyboardInterrupt):
        return "pardem: interrupted"
    if isinstance(e, PardemError):
        return f"pardem: error: {e}"
    return f"pardem: error: {type(e).__name__}: {e}"


def clear_run_log(folder, ranks: int = 1) -> None:
    """``--fresh``: the run log of ``folder`` starts over (emptied when open, else deleted)."""
    path = Path(folder) / RUN_LOG
    h = _run_logs.get(path.resolve())
    if h is not None:
        h.restart(ranks)
    else:
        path.unlink(missing_ok=True)
