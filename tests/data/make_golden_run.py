"""Write tests/data/golden_run.npz: the reference of tests/test_golden_run.py.

The set-up of make_regression.py (40 overlapping polydisperse spheres in a cylinder, on a rectangle, against a
tilted plane and under a descending lid; rrlinear with friction, rolling resistance, both dashpots, PFC local
damping, tilted gravity), with its velocities and spins scaled by V_SCALE (to about 0.6 m/s and 200 rad/s, so
that contacts last), run for STEPS steps with the automatic timestep instead of the fixed one. Over the run the neighbour list is rebuilt many times (the kinematic cap and the
half-skin rule), contacts live across rebuilds with their history carried over, the step is re-evaluated every
50 steps, and contacts slide (|Fs| = mu kn delta) and reach the rolling limit (|Mr| = mu_r Rbar kn delta):
tests/test_golden_run.py asserts each of these on the run it makes, so the reference covers them.

Stored: the inputs (``in_*``), the scenario as JSON, and the outputs: the timestep and the contact counts
(pairs, walls) at every step, the number of builds, and after steps SAVE_AT the positions, velocities,
angular velocities, the ball-ball history table and the ball-wall history (suffix ``_<step>``).

Usage (from the repository root):  PYTHONPATH=. python tests/data/make_golden_run.py
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

import make_regression

HERE = Path(__file__).resolve().parent
OUT = HERE / "golden_run.npz"
STEPS = 400
SAVE_AT = (100, 250, 400)
V_SCALE = 0.2


def make_inputs():
    inputs = make_regression.make_inputs()
    inputs["v"] = inputs["v"] * V_SCALE
    inputs["w"] = inputs["w"] * V_SCALE
    return inputs


def scenario() -> dict:
    cfg = make_regression.scenario()
    cfg["simulation"]["timestep"] = "auto"
    return cfg


def run(inputs, watch=None) -> dict:
    """The golden run; ``watch(sim, x_before)`` is called after every step with the positions at which that
    step's forces were computed."""
    sim = make_regression.build(inputs, scenario())
    dts, counts = np.empty(STEPS), np.empty((STEPS, 2), np.int64)
    out = {"dt": dts, "contacts": counts}
    for k in range(STEPS):
        x_before, gid_before = sim.state.x.copy(), sim.state.gid.copy()
        sim.step(1)
        dts[k] = sim.dt
        counts[k] = sim.n_contacts, sim.n_wall_contacts
        if watch is not None:  # x_before in the storage order after the step (a reorder permutes it)
            by_gid = np.argsort(gid_before)
            watch(sim, x_before[by_gid[np.searchsorted(gid_before[by_gid], sim.state.gid)]])
        if k + 1 in SAVE_AT:
            g = sim.gathered()  # in gid order
            keys, hist = sim.nlist.history_table()
            out.update({f"x_{k + 1}": g.x, f"v_{k + 1}": g.v, f"w_{k + 1}": g.w,
                        f"hist_keys_{k + 1}": keys, f"hist_{k + 1}": hist, f"wall_hist_{k + 1}": g.wall_hist})
    # the builds the motion asked for: a spatial reorder (pardem/order.py) adds one of its own
    out["builds"] = np.array(sim.nlist.builds - sim.order.reorders)
    return out


def main():
    inputs = make_inputs()
    out = run(inputs)
    make_regression.save(OUT, inputs, out, scenario())
    print(f"wrote {OUT}: {STEPS} steps, {int(out['builds'])} builds, dt {out['dt'].min():.3g}-{out['dt'].max():.3g} s, "
          f"pairs with history at steps {SAVE_AT}: {[len(out[f'hist_keys_{k}']) for k in SAVE_AT]}")


if __name__ == "__main__":
    main()
