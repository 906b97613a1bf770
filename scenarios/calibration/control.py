"""How a sweep stops before its end: :class:`Paused` (``--max-runs``) and :class:`Stopped` (a signal).

Raised by the rounds of the searches (:mod:`.driver`) and by the validation runs (:mod:`.validation`), and
caught by the command (:func:`scenarios.calibration.run_command`); ``--status`` reads a :class:`Paused`
(:mod:`.status`). Its own module, so that the driver and the validation import it and not each other.
"""
from __future__ import annotations


class Paused(Exception):
    """The sweep stopped after ``max_runs`` runs of this invocation; the same command goes on. ``round`` (the
    round of the searches it stopped in, 0 for the validation run), ``tasks`` (every run of that round),
    ``todo`` (the folders of those not finished) and ``records`` (every finished run so far) say where."""

    def __init__(self, message, round=0, tasks=(), todo=(), records=None):
        super().__init__(message)
        self.round = round
        self.tasks = list(tasks)
        self.todo = set(todo)
        self.records = dict(records or {})


class Stopped(Exception):
    """A signal (SIGTERM, SIGINT) stopped runs of the batch; they wrote their checkpoints. ``signal``: its
    number. Raised on every rank (the records are gathered first), so the ranks end together."""

    def __init__(self, signal: int):
        super().__init__(f"stopped by signal {signal}")
        self.signal = signal
