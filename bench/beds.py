"""Variants of a settled bed (CSV: id,x,y,z,radius,vx,vy,vz,wx,wy,wz) for the weak-scaling runs.

    python bench/beds.py half   IN.csv.gz OUT.csv.gz WIDTH
        the spheres lying entirely at x <= W/2 (the bed cut in half; its cut face loses its contacts)
    python bench/beds.py mirror IN.csv.gz OUT.csv.gz WIDTH
        the bed and its mirror image across its wall at x = W: twice the spheres in a box 2W wide
    python bench/beds.py renumber IN.csv.gz OUT.csv.gz [CURVE [CELL]]
        the same spheres with their ids renumbered along the Morton curve of pardem/order.py (the grid a
        reorder would use: the min corner, a cell of the smallest diameter): the set of ids is kept, the id
        order becomes spatial, so gid order is curve order (the reference for the pair-loop timing of a bed
        whose ids are spatially random). CURVE ``hilbert`` takes the 3-D Hilbert curve on the same grid,
        ``lex`` the cells' rows (z slowest, then y, then x: LAMMPS' atom sort); CELL is the grid's cell in
        smallest diameters (default 1). Run with ``neighbor.reorder_interval = 0``, such a bed keeps that order.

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


def hilbert_codes(i, bits):
    """Index along the 3-D Hilbert curve of integer cells ``i`` (n, 3), each below 2^bits (Skilling's transpose
    algorithm, AIP Conf. Proc. 707, 381, 2004): consecutive indices are face-adjacent cells."""
    X = [i[:, 0].copy(), i[:, 1].copy(), i[:, 2].copy()]
    q = 1 << (bits - 1)
    while q > 1:  # inverse undo of the excess work
        p = q - 1
        for a in range(3):
            hit = (X[a] & q) != 0
            X[0] = np.where(hit, X[0] ^ p, X[0])
            t = np.where(hit, 0, (X[0] ^ X[a]) & p)
            X[0] ^= t
            X[a] ^= t
        q >>= 1
    for a in range(1, 3):  # Gray encode
        X[a] ^= X[a - 1]
    t = np.zeros_like(X[0])
    q = 1 << (bits - 1)
    while q > 1:
        t = np.where((X[2] & q) != 0, t ^ (q - 1), t)
        q >>= 1
    code = np.zeros_like(X[0])
    for b in range(bits - 1, -1, -1):  # the transposed bits, interleaved
        for a in range(3):
            code = (code << 1) | (((X[a] ^ t) >> b) & 1)
    return code


def renumber(data, col, curve="morton", cells=1.0):
    from pardem.order import AXIS_BITS, CELLS, morton_codes
    x = data[:, [col["x"], col["y"], col["z"]]]
    lo = x.min(axis=0)
    cell = max(float(cells) * 2.0 * data[:, col["radius"]].min(), float(np.ptp(x, axis=0).max()) / CELLS)
    if curve == "morton":
        code = morton_codes(x, lo, cell)
    else:
        i = np.clip(np.floor((x - lo) / cell), 0, CELLS - 1).astype(np.int64)
        if curve == "hilbert":
            code = hilbert_codes(i, AXIS_BITS)
        elif curve == "lex":
            n = i.max(axis=0) + 1
            code = (i[:, 2] * n[1] + i[:, 1]) * n[0] + i[:, 0]
        else:
            raise SystemExit(f"pardem: CURVE: {curve!r} is not one of morton, hilbert, lex")
    ids = data[:, col["id"]]
    out = data[np.lexsort((ids, code))]
    out[:, col["id"]] = np.sort(ids)
    return out


def main(mode, src, dst, *rest):
    with gzip.open(src, "rt") as f:
        header = f.readline().strip()
        data = np.loadtxt(f, delimiter=",", ndmin=2)
    col = {name: i for i, name in enumerate(header.split(","))}
    if mode == "renumber":
        out = renumber(data, col, *rest[:1], *map(float, rest[1:2]))
    else:
        out = {"half": half, "mirror": mirror}[mode](data, col, float(rest[0]))
    with gzip.open(dst, "wt") as f:
        f.write(header + "\n")
        np.savetxt(f, out, delimiter=",", fmt=["%d"] + ["%.17g"] * (len(col) - 1))
    print(len(out))


if __name__ == "__main__":
    main(*sys.argv[1:6])
