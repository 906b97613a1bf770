"""What the MPI test folders share: tests/mpi (2 ranks) and tests/mpi_ranks (3 or more ranks).

Each folder's conftest.py imports the hooks and the ``comm`` fixture below by name, so that pytest finds them
there, and adds its own rank-count check. Every rank runs the same tests; a failure on any rank aborts the
whole job. A failing rank would otherwise leave the others waiting forever in their next collective call;
aborting (as HOOMD-blue's test suite does) ends the job at once with a non-zero exit. The failing rank's
report is printed before the abort.
"""
from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

import pytest

from decomposition.comm import world


@pytest.fixture
def comm():
    return world()


@pytest.fixture(scope="session", autouse=True)
def shared_scratch():
    """One scratch folder for the whole session, made by rank 0 and known to every rank: every
    ``tempfile.mkdtemp`` of the tests lands inside it, and it is removed when the session ends without a
    failure. A failed test aborts the job before this teardown, so its files stay for the post-mortem."""
    c = world()
    base = c.bcast(tempfile.mkdtemp(prefix="pardem-mpi-tests-") if c.rank == 0 else None)
    before, tempfile.tempdir = tempfile.tempdir, base
    yield Path(base)
    tempfile.tempdir = before
    c.barrier()
    if c.rank == 0:
        shutil.rmtree(base, ignore_errors=True)


def check_ranks(folder: str, command: str, ok, wanted: str) -> None:
    """Assert that this run's rank count passes ``ok(size)``; the message says how to run ``folder``."""
    size = world().size
    assert ok(size), f"{folder} runs on {wanted} MPI ranks, this is {size}: {command}"


def mark_mpi(items, folder: Path) -> None:
    """Mark every collected test inside ``folder`` with ``mpi``."""
    for item in items:
        if folder in Path(str(item.fspath)).resolve().parents:
            item.add_marker(pytest.mark.mpi)


def abort_if_failed(report) -> None:
    c = world()
    if c.size > 1 and report.failed:
        sys.stderr.write(f"\n[rank {c.rank}] {report.nodeid} failed ({report.when}):\n{report.longreprtext}\n"
                         f"[rank {c.rank}] aborting all ranks\n")
        c.abort(1)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    abort_if_failed(outcome.get_result())


def pytest_collectreport(report):
    abort_if_failed(report)


def pytest_sessionfinish(session, exitstatus):
    c = world()
    if c.size > 1 and exitstatus not in (0, 5):
        c.abort(int(exitstatus) or 1)
