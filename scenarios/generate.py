"""Particle generation from a PSD: sphere sizes drawn to a target mass, then placed without overlaps.

Sizes (:func:`draw_sizes`)
    Stratified by sieve interval. The fines below the scalping size are removed first and their mass is
    reported. Interval k of the remaining curve gets the cumulative target T_k = M (P(s_k) - P(s_min)) / 100;
    inside an interval the mass is uniform in ln d (the log-linear interpolation of the table), so diameters
    are drawn with number density proportional to d^-3 in ln d, by inverse transform:
    d = (a^-3 - U (a^-3 - b^-3))^(-1/3). Particles are added to interval k while that brings the cumulative
    mass closer to T_k (add while m_cum + m/2 <= T_k). Hence at every sieve the generated mass passing is
    within half a particle of the largest size of that interval of its target, and the total mass within
    half a largest particle of M; between sieves the curve carries the ordinary sampling error.

Placement (:func:`place_rsa`, :func:`fill_region`)
    Random sequential addition, largest first: each sphere tries up to ``max_tries`` uniform positions in the
    region and keeps the first that overlaps no sphere placed before. Overlap tests go through a cell grid in
    which every placed sphere is entered in all the cells its bounding box covers, so a candidate only looks
    at the cells of its own bounding box (exact: two overlapping spheres share a point, hence a cell). RSA
    jams near a solid fraction of 0.38 for equal spheres (higher for wide PSDs); when the target is denser
    than RSA reaches, :func:`fill_region` places the set looser in a taller region over the same base and
    reports ``poured = True``: the scenario then lets gravity settle it (pours it in).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pardem.errors import ConfigError
from pardem.jit import kernel
from pardem.state import ParticleState

from .psd import PSD, spheres_per_kg


# -- sizes ------------------------------------------------------------------------------------------------
@dataclass
class SizeDraw:
    """Diameters (m, descending) and the mass report of a draw."""

    diameters: np.ndarray
    density: float
    psd: PSD                 # the curve actually targeted (after scalping, 0-100%)
    requested_mass_kg: float  # specimen mass before scalping
    scalped_fraction: float   # fraction of the requested mass below the scalping size (removed)
    target_mass_kg: float     # requested x (1 - scalped fraction)

    @property
    def masses(self) -> np.ndarray:
        return math.pi / 6.0 * self.diameters**3 * self.density

    @property
    def mass_kg(self) -> float:
        return float(self.masses.sum())

    def report(self) -> dict:
        from .psd import mass_passing
        gen = mass_passing(self.diameters * 1e3, self.masses, self.psd.sizes_mm)
        return {"particles": int(self.diameters.size), "requested_mass_kg": self.requested_mass_kg,
                "scalping_size_mm": self.psd.d_min, "scalped_fraction": self.scalped_fraction,
                "scalped_mass_kg": self.requested_mass_kg * self.scalped_fraction,
                "target_mass_kg": self.target_mass_kg, "generated_mass_kg": self.mass_kg,
                "largest_particle_kg": float(self.masses.max()) if self.diameters.size else 0.0,
                "sieves_mm": self.psd.sizes_mm.tolist(), "target_passing_percent": self.psd.passing.tolist(),
                "generated_passing_percent": gen.tolist()}


def expected_count(psd: PSD, mass_kg: float, density: float) -> float:
    """Expected number of spheres in mass_kg of the curve (sum over intervals of M_k x spheres per kg)."""
    w = np.diff(psd.passing) / 100.0
    return float(sum(mass_kg * wk * spheres_per_kg(a, b, density)
                     for wk, a, b in zip(w, psd.sizes_mm[:-1], psd.sizes_mm[1:]) if wk > 0))


def draw_sizes(psd: PSD, mass_kg: float, density: float, rng: np.random.Generator,
               min_size_mm: float | None = None, max_particles: int = 2_000_000) -> SizeDraw:
    """Draw sphere diameters whose mass-weighted PSD follows ``psd`` for a specimen of ``mass_kg`` (before
    scalping at ``min_size_mm``); reproducible for a given generator state."""
    if not mass_kg > 0.0:
        raise ConfigError("psd", f"specimen mass must be > 0 kg, got {mass_kg!r}")
    curve, removed = psd.scalp(min_size_mm)
    target = mass_kg * (1.0 - removed)
    n_exp = expected_count(curve, target, density)
    if n_exp > max_particles:
        raise ConfigError("psd.min_size_mm", f"{target:.4g} kg of {psd.name or 'this PSD'} above "
                                             f"{curve.d_min:g} mm is about {n_exp:.3g} spheres (limit "
                                             f"{max_particles}); raise the scalping size")
    rho_c = math.pi / 6.0 * density
    parts = []
    cum = 0.0
    for k in range(len(curve.sizes_mm) - 1):
        a, b = curve.sizes_mm[k] * 1e-3, curve.sizes_mm[k + 1] * 1e-3
        t_k = target * curve.passing[k + 1] / 100.0
        if curve.passing[k + 1] == curve.passing[k]:
            continue
        while True:
            n_left = max(t_k - cum, 0.0) * spheres_per_kg(a * 1e3, b * 1e3, density)
            u = rng.random(int(1.2 * n_left) + 16)
            d = (a**-3 - u * (a**-3 - b**-3)) ** (-1.0 / 3.0)
            m = rho_c * d**3
            before = cum + np.concatenate([[0.0], np.cumsum(m)[:-1]])
            ok = before + 0.5 * m <= t_k
            stop = int(np.argmin(ok)) if not ok.all() else len(d)
            parts.append(d[:stop])
            cum += float(m[:stop].sum())
            if stop < len(d):
                break
    d = np.sort(np.concatenate(parts) if parts else np.zeros(0))[::-1].copy()
    return SizeDraw(d, density, curve, mass_kg, removed, target)


# -- regions ----------------------------------------------------------------------------------------------
REGION_CYLINDER, REGION_BOX = 0, 1


@dataclass
class Region:
    """A vertical cylinder (centre x, y; base z0; radius; height) or an axis-aligned box (lo, hi), in m.
    ``params`` is the kernel's row: cylinder (cx, cy, z0, R, H, 0), box (x0, y0, z0, x1, y1, z1)."""

    kind: int
    params: np.ndarray

    @classmethod
    def cylinder(cls, cx, cy, z0, radius, height) -> "Region":
        return cls(REGION_CYLINDER, np.array([cx, cy, z0, radius, height, 0.0], float))

    @classmethod
    def box(cls, lo, hi) -> "Region":
        return cls(REGION_BOX, np.array(list(lo) + list(hi), float))

    @property
    def base_area(self) -> float:
        p = self.params
        return math.pi * p[3] ** 2 if self.kind == REGION_CYLINDER else (p[3] - p[0]) * (p[4] - p[1])

    @property
    def height(self) -> float:
        p = self.params
        return p[4] if self.kind == REGION_CYLINDER else p[5] - p[2]

    @property
    def volume(self) -> float:
        return self.base_area * self.height

    def with_height(self, h: float) -> "Region":
        p = self.params.copy()
        if self.kind == REGION_CYLINDER:
            p[4] = h
        else:
            p[5] = p[2] + h
        return Region(self.kind, p)

    def bounds(self):
        p = self.params
        if self.kind == REGION_CYLINDER:
            return (np.array([p[0] - p[3], p[1] - p[3], p[2]]), np.array([p[0] + p[3], p[1] + p[3], p[2] + p[4]]))
        return p[:3].copy(), p[3:].copy()

    def contains(self, x, r) -> np.ndarray:
        """True where the sphere (centre x, radius r) lies wholly inside the region."""
        p = self.params
        x = np.atleast_2d(x)
        if self.kind == REGION_CYLINDER:
            rho = np.hypot(x[:, 0] - p[0], x[:, 1] - p[1])
            return (rho + r <= p[3] * (1 + 1e-12)) & (x[:, 2] - r >= p[2] - 1e-12) & \
                (x[:, 2] + r <= p[2] + p[4] + 1e-12)
        return np.all((x - r[:, None] >= p[:3] - 1e-12) & (x + r[:, None] <= p[3:] + 1e-12), axis=1)


@kernel
def grow_entries(nxt, who, used: int, need: int):
    """The entry arrays of an RSA cell grid (next entry, sphere) with room for ``need`` entries: the same
    arrays if they have it, else copies of their first ``used`` entries in arrays twice as long (or more)."""
    cap = nxt.shape[0]
    if need <= cap:
        return nxt, who
    while cap < need:
        cap *= 2
    nxt2 = np.empty(cap, np.int64)
    who2 = np.empty(cap, np.int64)
    nxt2[:used] = nxt[:used]
    who2[:used] = who[:used]
    return nxt2, who2


@kernel
def _rsa(radius, kind, p, lo, h, dims, seed, max_tries, x):
    """Place spheres in order by random sequential addition; returns how many were placed (stops at the first
    that finds no free position in max_tries draws)."""
    np.random.seed(seed)
    n = radius.shape[0]
    nx, ny, nz = dims[0], dims[1], dims[2]
    head = np.full(nx * ny * nz, -1, np.int64)
    cap = 4 * n + 1024
    nxt = np.empty(cap, np.int64)
    who = np.empty(cap, np.int64)
    used = 0
    for i in range(n):
        r = radius[i]
        placed = False
        for _ in range(max_tries):
            if kind == 0:
                room = p[3] - r
                hz = p[4] - 2.0 * r
                if room < 0.0 or hz < 0.0:
                    return i
                rho = room * math.sqrt(np.random.random())
                th = 2.0 * math.pi * np.random.random()
                cx = p[0] + rho * math.cos(th)
                cy = p[1] + rho * math.sin(th)
                cz = p[2] + r + hz * np.random.random()
            else:
                if p[3] - p[0] < 2 * r or p[4] - p[1] < 2 * r or p[5] - p[2] < 2 * r:
                    return i
                cx = p[0] + r + (p[3] - p[0] - 2 * r) * np.random.random()
                cy = p[1] + r + (p[4] - p[1] - 2 * r) * np.random.random()
                cz = p[2] + r + (p[5] - p[2] - 2 * r) * np.random.random()
            i0 = max(int(math.floor((cx - r - lo[0]) / h)), 0)
            i1 = min(int(math.floor((cx + r - lo[0]) / h)), nx - 1)
            j0 = max(int(math.floor((cy - r - lo[1]) / h)), 0)
            j1 = min(int(math.floor((cy + r - lo[1]) / h)), ny - 1)
            k0 = max(int(math.floor((cz - r - lo[2]) / h)), 0)
            k1 = min(int(math.floor((cz + r - lo[2]) / h)), nz - 1)
            free = True
            for a in range(i0, i1 + 1):
                for b in range(j0, j1 + 1):
                    for c in range(k0, k1 + 1):
                        e = head[(a * ny + b) * nz + c]
                        while e >= 0:
                            j = who[e]
                            dx = x[j, 0] - cx
                            dy = x[j, 1] - cy
                            dz = x[j, 2] - cz
                            s = (r + radius[j]) * (1.0 + 1e-9)
                            if dx * dx + dy * dy + dz * dz < s * s:
                                free = False
                                break
                            e = nxt[e]
                        if not free:
                            break
                    if not free:
                        break
                if not free:
                    break
            if not free:
                continue
            x[i, 0] = cx
            x[i, 1] = cy
            x[i, 2] = cz
            nxt, who = grow_entries(nxt, who, used, used + (i1 - i0 + 1) * (j1 - j0 + 1) * (k1 - k0 + 1))
            for a in range(i0, i1 + 1):
                for b in range(j0, j1 + 1):
                    for c in range(k0, k1 + 1):
                        cell = (a * ny + b) * nz + c
                        nxt[used] = head[cell]
                        who[used] = i
                        head[cell] = used
                        used += 1
            placed = True
            break
        if not placed:
            return i
    return n


def place_rsa(radii, region: Region, rng: np.random.Generator, max_tries: int = 500):
    """RSA of spheres (radii in m, placed in the given order) in ``region``. Returns (positions (n, 3),
    number placed); positions beyond the number placed are undefined."""
    radii = np.ascontiguousarray(radii, float)
    n = radii.size
    x = np.zeros((n, 3))
    if n == 0:
        return x, 0
    lo, hi = region.bounds()
    rmin, rmax = float(radii.min()), float(radii.max())
    h = max(2.0 * rmin, rmax / 8.0, float(np.max(hi - lo)) / 400.0)
    dims = np.maximum(np.ceil((hi - lo) / h).astype(np.int64), 1)
    seed = int(rng.integers(0, 2**31 - 1))
    placed = _rsa(radii, region.kind, region.params, lo, h, dims, seed, max_tries, x)
    return x, int(placed)


@dataclass
class Fill:
    """Result of :func:`fill_region`: positions (m), the region used and its solid fraction; ``poured`` when
    the set was placed looser than asked, in a taller region, to be settled by gravity."""

    x: np.ndarray
    region: Region
    solid_fraction: float
    target_solid_fraction: float
    poured: bool

    def report(self) -> dict:
        return {"fill_solid_fraction": self.solid_fraction, "fill_target_porosity": 1 - self.target_solid_fraction,
                "fill_porosity": 1.0 - self.solid_fraction, "fill_height_m": self.region.height,
                "poured": self.poured}


def fill_region(radii, region: Region, porosity: float, rng: np.random.Generator, max_tries: int = 500,
                key: str = "porosity") -> Fill:
    """Place the spheres over the base of ``region`` at the target porosity: the region's height is set to
    V_solid / ((1 - porosity) A). When RSA cannot reach that density, the solid fraction is lowered by steps
    of 15% (the region grows taller, above the original top) until every sphere fits; the caller pours it."""
    radii = np.asarray(radii, float)
    v_solid = float(np.sum(4.0 / 3.0 * math.pi * radii**3))
    phi_target = 1.0 - porosity
    phi = phi_target
    while phi > 0.02:
        reg = region.with_height(max(v_solid / (phi * region.base_area), 2.05 * float(radii.max())))
        x, placed = place_rsa(radii, reg, rng, max_tries)
        if placed == radii.size:
            return Fill(x, reg, v_solid / reg.volume, phi_target, phi < phi_target)
        phi *= 0.85
    raise ConfigError(key, "cannot place the particles in the region (is it narrower than the largest "
                           "particle?)")


def make_state(x, diameters, density, gid0: int, n_walls: int, dump: int = 0, group: int = 0) -> ParticleState:
    """A ParticleState of new local spheres at rest with gids gid0, gid0 + 1, ..."""
    n = len(diameters)
    return ParticleState.from_spheres(np.arange(gid0, gid0 + n, dtype=np.int64), x, 0.5 * np.asarray(diameters),
                                      density, dump=np.full(n, dump), group=np.full(n, group), n_walls=n_walls)
