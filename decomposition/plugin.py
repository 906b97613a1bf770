"""decomposition's entry point into pardem (:mod:`pardem.plugins`): the domain of an MPI launch, the abort of
every rank, the number of ranks, and (by importing the package) the ``[decomposition]`` section."""
from __future__ import annotations


def register() -> None:
    from pardem import plugins

    from . import make_domain, parallel_abort
    from .comm import launched_by_mpi, world

    def world_size() -> int:
        return world().size if launched_by_mpi() else 1

    plugins.set_parallel(make_domain, parallel_abort, world_size)
