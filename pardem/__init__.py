"""pardem: MPI-parallel discrete element method for mining waste-rock disposal.

Python API::

    import pardem
    sim = pardem.Simulation.from_toml("scenario.toml", overrides=["contact.friction=0.3"])
    sim.step(1000)
    sim.state.x          # (n, 3) positions of this rank's particles, ordered by gid
    pardem.run(sim, "out/")   # to the scenario's duration, with output
"""
from .errors import ConfigError, PardemError, SimulationError
from .runner import run
from .simulation import Simulation, warmup
from .state import ParticleState

__all__ = ["Simulation", "warmup", "ParticleState", "run", "PardemError", "ConfigError", "SimulationError"]
__version__ = "0.1.0"
