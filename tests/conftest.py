"""Shared test helpers, and what plain ``pytest`` collects.

``pytest`` (or ``pytest tests``) runs the serial tests. The tests in tests/mpi need two MPI ranks, those in
tests/mpi_ranks three or four: outside an MPI launch both folders are left out of the collection, and the
summary says how to run them:

    .venv/bin/mpiexec -n 2 .venv/bin/python -m pytest -q tests/mpi -p no:cacheprovider --timeout=300
    .venv/bin/mpiexec -n 3 .venv/bin/python -m pytest -q tests/mpi_ranks -p no:cacheprovider --timeout=300

(``bash tests/run.sh`` runs all of them, tests/mpi_ranks on 3 and on 4 ranks.) Markers: ``mpi`` (every test in
tests/mpi and tests/mpi_ranks, added by their conftest.py) and ``slow`` (reduced scenario runs and long physics
checks): ``pytest -m "not slow"`` is the quick pass.
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_BENCH = ROOT.parent / "shared" / "bench"
HERE = Path(__file__).resolve().parent
#: the MPI test folders, each with the ranks it needs and the command that runs it
MPI_DIRS = {
    HERE / "mpi": ("2 MPI ranks",
                   ".venv/bin/mpiexec -n 2 .venv/bin/python -m pytest -q tests/mpi -p no:cacheprovider --timeout=300"),
    HERE / "mpi_ranks": ("3 or 4 MPI ranks (a rank with neighbours on both sides)",
                         ".venv/bin/mpiexec -n 3 .venv/bin/python -m pytest -q tests/mpi_ranks -p no:cacheprovider "
                         "--timeout=300"),
}
_MPI_LEFT_OUT = pytest.StashKey[set]()
_MPI_LAUNCH = pytest.StashKey[bool]()


@pytest.fixture(autouse=True)
def _pardem_logging():
    """Every test starts with pardem's default logging (INFO to stdout, warnings to stderr): a CLI call with
    --quiet in an earlier test must not silence the next one's messages."""
    from pardem import log
    log.configure()
    yield


def _launched_by_mpi() -> bool:
    """decomposition.comm.launched_by_mpi, read from its file: importing the decomposition package here would
    register its [decomposition] section before the scenario kinds' and change the order of the key reference
    that test_docs.py compares."""
    spec = importlib.util.spec_from_file_location("_pardem_launch", ROOT / "decomposition" / "comm.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.launched_by_mpi()


def _mpi_dir(path: Path):
    """The MPI test folder that ``path`` is or lies in, else None."""
    for d in MPI_DIRS:
        if path == d or d in path.parents:
            return d
    return None


def pytest_ignore_collect(collection_path, config):
    """Leave tests/mpi and tests/mpi_ranks out unless an MPI launcher started this process."""
    folder = _mpi_dir(Path(collection_path).resolve())
    if folder is None:
        return None
    if _MPI_LAUNCH not in config.stash:
        config.stash[_MPI_LAUNCH] = _launched_by_mpi()
    if not config.stash[_MPI_LAUNCH]:
        config.stash.setdefault(_MPI_LEFT_OUT, set()).add(folder)
        return True
    return None


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    left_out = sorted(config.stash.get(_MPI_LEFT_OUT, set()))
    for folder in left_out:
        ranks, command = MPI_DIRS[folder]
        terminalreporter.write_line(f"tests/{folder.name} left out: those tests need {ranks}; run them with\n"
                                    f"    {command}", yellow=True)
    if left_out:
        terminalreporter.write_line("(bash tests/run.sh runs the serial and the MPI tests)", yellow=True)


@pytest.fixture
def base_config():
    """A minimal valid scenario dict (rrlinear, no damping, a floor) that tests adapt."""
    return {
        "simulation": {"duration": 0.1, "gravity": [0.0, 0.0, -9.81]},
        "contact": {"model": "rrlinear", "effective_modulus": 1.0e7, "stiffness_ratio": 1.0, "friction": 0.5,
                    "rolling_friction": 0.1, "local_damping": 0.0},
        "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}],
        "particles": [],
    }
