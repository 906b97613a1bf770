"""Domain decomposition for MPI runs: slabs along one axis, ghosts, migration, dynamic load balance.

:func:`make_domain` returns the domain object for the current launch: pardem's serial stand-in
(:class:`pardem.domain.SerialDomain`) on one rank, a :class:`SlabDomain` over MPI on several. Importing this
package adds the ``[decomposition]`` section to the scenario schema. mpi4py is imported only in
:mod:`decomposition.comm`, and only when an MPI launcher started the process.
"""
from pardem import config as _config
from pardem.domain import SerialDomain

from .config import DECOMPOSITION
from .slab_domain import SlabDomain

_config.SECTIONS.setdefault("decomposition", DECOMPOSITION)

__all__ = ["SlabDomain", "make_domain", "parallel_abort"]


def make_domain():
    """The domain of this process: a SlabDomain under MPI with more than one rank, else a SerialDomain."""
    from .comm import world
    comm = world()
    if comm.size > 1:
        return SlabDomain(comm)
    return SerialDomain()


def parallel_abort(message: str, code: int) -> bool:
    """Under MPI with several ranks: print ``message`` tagged with this rank and abort every rank with exit
    status ``code`` (does not return). Serial: returns False and the caller exits normally.

    Ranks other than 0 wait half a second first, so an error raised on every rank (a scenario error) is
    printed once, by rank 0, before its abort ends the others."""
    from .comm import launched_by_mpi, world
    if not launched_by_mpi():
        return False
    comm = world()
    if comm.size <= 1:
        return False
    import sys
    import time
    if comm.rank != 0:
        time.sleep(0.5)
    prefix = "pardem: error: "
    text = message[len(prefix):] if message.startswith(prefix) else message
    print(f"{prefix}[rank {comm.rank}] {text}", file=sys.stderr, flush=True)
    time.sleep(0.2)  # the launcher forwards the line before the abort tears the job down (it can drop it)
    comm.abort(code)
    return True
