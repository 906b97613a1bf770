"""MPI test session: every rank runs the same tests; a failure on any rank aborts the whole job.

Run with (tests/run.sh does this):

    timeout 900 mpiexec -n 2 python -m pytest -q tests/mpi -p no:cacheprovider --timeout=300

A failing rank would otherwise leave the other rank waiting forever in its next collective call; aborting
(as HOOMD-blue's test suite does) ends the job at once with a non-zero exit. The failing rank's report is
printed before the abort.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

from decomposition.comm import world

HERE = Path(__file__).resolve().parent


@pytest.fixture
def comm():
    return world()


@pytest.fixture(autouse=True)
def _on_two_ranks():
    """Every MPI test checks that it runs on 2 ranks: on one rank most of them would pass without testing
    anything parallel."""
    size = world().size
    assert size == 2, (f"tests/mpi runs on 2 MPI ranks, this is {size}: "
                       "mpiexec -n 2 python -m pytest tests/mpi -p no:cacheprovider --timeout=300")


def pytest_collection_modifyitems(config, items):
    for item in items:
        if HERE in Path(str(item.fspath)).resolve().parents:
            item.add_marker(pytest.mark.mpi)


def _abort_if_failed(report):
    c = world()
    if c.size > 1 and report.failed:
        sys.stderr.write(f"\n[rank {c.rank}] {report.nodeid} failed ({report.when}):\n{report.longreprtext}\n"
                         f"[rank {c.rank}] aborting all ranks\n")
        c.abort(1)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    _abort_if_failed(outcome.get_result())


def pytest_collectreport(report):
    _abort_if_failed(report)


def pytest_sessionfinish(session, exitstatus):
    c = world()
    if c.size > 1 and exitstatus not in (0, 5):
        c.abort(int(exitstatus) or 1)
