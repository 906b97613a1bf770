"""Exceptions that pardem turns into one clear line and a non-zero exit."""


class PardemError(Exception):
    """An error the user can fix: the command line prints ``pardem: error: <message>`` and exits 2."""


class ConfigError(PardemError):
    """A scenario key or value is wrong. The message names the key and the reason."""

    def __init__(self, key: str, reason: str):
        super().__init__(f"{key}: {reason}")
        self.key = key
        self.reason = reason


class SimulationError(PardemError):
    """The simulation cannot go on (a particle left the domain, a timestep limit was broken, ...)."""
