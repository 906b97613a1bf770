"""A run's log file, ``DIR/run.log``: every message of the ``pardem`` logger (INFO and above, ``--quiet`` or
not) and every progress line of the runs in the folder, appended to while :func:`run_log` is open, on rank 0
only. Each opening starts with a line naming the version, the date, the host, the ranks and the command, so
that the sittings of a resumed run follow each other in one file; an error that ends the command after its
run began is its last line, and a command refused before (a bad input) writes nothing.
"""
from __future__ import annotations

import contextlib
import logging
import socket
import sys
import time
from pathlib import Path

from . import log

#: the run's log file in its folder
RUN_LOG = "run.log"


class RunLog(logging.Handler):
    """``DIR/run.log``, appended to: the ``pardem`` logger's messages (:meth:`emit`) and the progress lines
    (:meth:`line`). A write that fails (a full disk) is dropped: the log never ends a run."""

    def __init__(self, path: Path):
        super().__init__(logging.INFO)
        self.path = path
        self.depth = 0
        #: the run began in this opening (:meth:`begin`); before, a failure leaves the file as it was
        self.started = False
        self.ranks = 1
        self.setFormatter(logging.Formatter("%(message)s"))
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.file = open(path, "a", encoding="utf-8")
            self.size0 = self.file.tell()
        except OSError:  # the run reports its own write errors (pardem.errors.RunIOError)
            self.file, self.size0 = None, 0

    def begin(self, text: str) -> None:
        """The line that the run starts (or goes on) with; from here on a failure is logged."""
        self.started = True
        self.line(text)

    def undo(self) -> None:
        """Leave the file as the opening found it: a command that failed before its run began writes nothing."""
        try:
            self.file.truncate(self.size0)
        except (AttributeError, OSError, ValueError):
            pass

    def line(self, text: str) -> None:
        try:
            self.file.write(text + "\n")
            self.file.flush()
        except (AttributeError, OSError, ValueError):
            pass

    def emit(self, record) -> None:
        self.line(self.format(record))

    def start(self, ranks: int) -> None:
        """The line that opens a sitting: version, date (UTC), host, ranks and the command."""
        from .version import __version__
        self.ranks = ranks
        stamp = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())
        command = " ".join(["pardem"] + sys.argv[1:]) if Path(sys.argv[0]).name in ("pardem", "__main__.py") \
            else " ".join(sys.argv)
        self.line(f"=== pardem {__version__}, {stamp} UTC, {socket.gethostname()}, {ranks} rank(s): {command}")

    def restart(self) -> None:
        """Empty the file (``--fresh`` deletes the run it logged) and open it again with its first line."""
        try:
            self.file.seek(0)
            self.file.truncate()
        except (AttributeError, OSError, ValueError):
            pass
        self.size0 = 0
        self.start(self.ranks)

    def close(self) -> None:
        try:
            if self.file is not None:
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
        log.get().addHandler(h)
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
        log.get().removeHandler(h)
        h.close()


def error_text(e: BaseException) -> str:
    """The last line of a run log that an exception ended."""
    from .errors import PardemError
    if isinstance(e, KeyboardInterrupt):
        return "pardem: interrupted"
    if isinstance(e, PardemError):
        return f"pardem: error: {e}"
    return f"pardem: error: {type(e).__name__}: {e}"


def clear_run_log(folder) -> None:
    """``--fresh``: the run log of ``folder`` starts over (emptied when open, else deleted)."""
    path = Path(folder) / RUN_LOG
    h = _run_logs.get(path.resolve())
    if h is not None:
        h.restart()
    else:
        path.unlink(missing_ok=True)
