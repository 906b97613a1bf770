"""pardem: MPI-parallel discrete element method for mining waste-rock disposal.

Python API::

    import pardem
    sim = pardem.Simulation.from_toml("scenario.toml", overrides=["contact.friction=0.3"])
    sim.step(1000)
    sim.state.x          # (n, 3) positions of this rank's particles, in spatial (code, gid) storage order
    sim.state.gid        # their ids; sim.gathered() gives all particles sorted by gid
    pardem.run(sim, "out/")   # to the scenario's duration, with output (refused if out/ holds a run)
    sim = pardem.resume("out/", "scenario.toml")   # continue the run in out/ (None: it holds none)
    pardem.run(sim, "out/")

Import pardem from anywhere but the folder that holds a clone named ``pardem``: there Python finds the clone
itself (a folder without ``__init__.py``) as a namespace package before the installed one, and
``pardem.Simulation`` is missing (README, "Installing").
"""
from .errors import ConfigError, PardemError, SimulationError
from .runner import resume, run
from .simulation import Simulation, warmup
from .state import ParticleState
from .version import __version__  # noqa: F401

__all__ = ["Simulation", "warmup", "ParticleState", "run", "resume", "PardemError", "ConfigError", "SimulationError"]
