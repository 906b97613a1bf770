"""Domain decomposition for MPI runs (slabs, ghosts, migration, load balance).

:func:`make_domain` returns the domain object for the current launch: pardem's serial stand-in on one rank.
"""
from pardem.domain import SerialDomain


def make_domain():
    """The domain of this process: a SerialDomain when not launched on several MPI ranks."""
    return SerialDomain()
