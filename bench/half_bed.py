"""Write half of a settled bed (the spheres lying entirely at x <= W/2) as a CSV for weak-scaling runs.

Usage: python bench/half_bed.py IN.csv.gz OUT.csv.gz WIDTH      (prints the number of spheres written)
"""
import gzip
import sys

import numpy as np

src, dst, width = sys.argv[1], sys.argv[2], float(sys.argv[3])
with gzip.open(src, "rt") as f:
    header = f.readline().strip()
    data = np.loadtxt(f, delimiter=",", ndmin=2)
cols = header.split(",")
x, r = data[:, cols.index("x")], data[:, cols.index("radius")]
keep = data[x + r <= 0.5 * width]
with gzip.open(dst, "wt") as f:
    f.write(header + "\n")
    np.savetxt(f, keep, delimiter=",", fmt=["%d"] + ["%.17g"] * (len(cols) - 1))
print(len(keep))
