"""The ``[decomposition]`` section of a scenario (used only when a run has more than one MPI rank).

All keys are optional. A serial run keeps the domain bounds (``axis``, ``lo``, ``hi``, ``delete_outflow``) the
same way (:func:`pardem.domain.outflow`); the other keys matter only on several ranks.

``axis``                 slab axis "x", "y" or "z" (default "x"): for a pile, the horizontal direction it grows in
``lo``, ``hi``           global domain bounds along the axis (m); default open-ended (the outer slabs reach
                         to infinity). A particle outside [lo, hi] is an error unless ``delete_outflow``.
``initial_split``        "cost": boundaries at the particle-count quantiles of the initial state (default);
                         "even": equal widths over [lo, hi]
``rebalance``            move the slab boundaries by measured cost (default true)
``rebalance_threshold``  rebalance when max/mean cost per rank exceeds this (default 1.10)
``rebalance_interval``   steps between two imbalance checks (default 200); checks happen at neighbour rebuilds
``pair_weight``          cost of one Verlet pair relative to one particle (default 1.0)
``delete_outflow``       delete particles that leave [lo, hi] and count them, instead of stopping (default false)
"""
from __future__ import annotations

from pardem.config import Key, check_table

DECOMPOSITION = {
    "axis": Key("str", "x", "", "slab axis", choices=("x", "y", "z")),
    "lo": Key("float", None, "m", "lower bound of the domain along the slab axis; default open"),
    "hi": Key("float", None, "m", "upper bound of the domain along the slab axis; default open"),
    "initial_split": Key("str", "cost", "", "first slab boundaries: particle-count quantiles or equal widths",
                         choices=("cost", "even")),
    "rebalance": Key("bool", True, "", "move slab boundaries by measured cost"),
    "rebalance_threshold": Key("float", 1.10, "", "rebalance above this max/mean cost per rank", lo=1.0),
    "rebalance_interval": Key("int", 200, "steps", "steps between imbalance checks", lo=1),
    "pair_weight": Key("float", 1.0, "", "cost of a Verlet pair relative to a particle", lo=0.0),
    "delete_outflow": Key("bool", False, "", "delete (and count) particles leaving [lo, hi] instead of stopping"),
}


def decomposition_config(cfg: dict) -> dict:
    """The validated [decomposition] table of a resolved scenario, defaults filled in."""
    given = {k: v for k, v in (cfg.get("decomposition") or {}).items() if v is not None}
    out = check_table("decomposition", given, DECOMPOSITION)
    if out["lo"] is not None and out["hi"] is not None and out["hi"] <= out["lo"]:
        from pardem.errors import ConfigError
        raise ConfigError("decomposition.hi", f"must be above decomposition.lo = {out['lo']:g}, got {out['hi']:g}")
    return out
