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

A run's log file, ``DIR/run.log``, gets every message (INFO and above, ``--quiet`` or not) as another handler
of this logger: :mod:`pardem.runlog`.
"""
from __future__ import annotations

import logging
import os
import sys

NAME = "pardem"
#: the level of a command's closing summary: shown with --quiet, sent to standard output
RESULT = 25
logging.addLevelName(RESULT, "RESULT")
#: environment variables holding this process's rank, per MPI launcher (MPICH hydra, Open MPI, PMIx, Slurm)
RANK_VARS = ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK", "SLURM_PROCID")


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
