"""Variants of a settled bed (CSV: id,x,y,z,radius,vx,vy,vz,wx,wy,wz) for the weak-scaling runs.

    python bench/beds.py half   IN.csv.gz OUT.csv.gz WIDTH
        the spheres lying entirely at x <= W/2 (the bed cut in half; its cut face loses its contacts)
    python bench/beds.py mirror IN.csv.gz OUT.csv.gz WIDTH
        the bed and its mirror image across its wall at x = W: twice the spheres in a box 2W wide
    python bench/beds.py renumber IN.csv.gz OUT.csv.gz
        the same spheres with their ids renumbered along the Morton curve of pardem/order.py (the grid a
        reorder would use: the min corner, a cell of the smallest diameter): the set of ids is kept, the id
        order becomes spatial, so gid order is curve order (the reference for the pair-loop timing of a bed
        whose ids are spatially random)

Each prints the number of spheres written.

In the mirrored bed each half keeps the contacts of the original, so a rank of a 2-rank run does the work of
the 1-rank run on the original, which the half bed does not. The spheres that rested against the wall at x = W
now press on their mirror images: ball-ball contacts replace those ball-wall ones. Mirrored across x = W:
x -> 2W - x, v_x -> -v_x, and the angular velocity as a pseudovector, (w_x, w_y, w_z) -> (w_x, -w_y, -w_z).
Mirrored spheres get id + the largest id.
"""
import gzip
import sys

import numpy as np


def half(data, col, width):
    return data[data[:, col["x"]] + data[:, col["radius"]] <= 0.5 * width]


def mirror(data, col, width):
    m = data.copy()
    m[:, col["id"]] += data[:, col["id"]].max()
    m[:, col["x"]] = 2.0 * width - data[:, col["x"]]
    for name in ("vx", "wy", "wz"):
        m[:, col[name]] *= -1.0
    return np.vstack([data, m])


def renumber(data, col, width=None):
    from pardem.order import CELLS, morton_codes
    x = data[:, [col["x"], col["y"], col["z"]]]
    lo = x.min(axis=0)
    cell = max(2.0 * data[:, col["radius"]].min(), float(np.ptp(x, axis=0).max()) / CELLS)
    code = morton_codes(x, lo, cell)
    ids = data[:, col["id"]]
    out = data[np.lexsort((ids, code))]
    out[:, col["id"]] = np.sort(ids)
    return out


def main(mode, src, dst, width=None):
    with gzip.open(src, "rt") as f:
        header = f.readline().strip()
        data = np.loadtxt(f, delimiter=",", ndmin=2)
    col = {name: i for i, name in enumerate(header.split(","))}
    out = {"half": half, "mirror": mirror, "renumber": renumber}[mode](data, col,
                                                                       None if width is None else float(width))
    with gzip.open(dst, "wt") as f:
        f.write(header + "\n")
        np.savetxt(f, out, delimiter=",", fmt=["%d"] + ["%.17g"] * (len(col) - 1))
    print(len(out))


if __name__ == "__main__":
    main(*sys.argv[1:5])
