"""Microstructure of the target (MODEL.md sections 4 and 6): voids, grains, bond disorder.

Everything is drawn from the case's seed, each feature from its own stream
(``numpy.random.SeedSequence(seed).spawn``), so switching grains on does not move the voids.
All three act on the target only; the flyer is a dense plate of the same material.

Voids are placed on the target's sites (rows 0 .. n_rows-1 of an ``n_rows x n_cols`` grid,
periodic in y) by random sequential addition: a candidate circle removes the sites whose centres
fall inside it; it is accepted when none of those sites is a face row, already removed, or a
lattice neighbour of a removed site, so that at least one intact particle lies between two voids
and between a void and a face. Placement stops when the removed fraction is within half a void
of the target porosity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lsmstudy.model.case import CaseError
from lsmstudy.model.lattice import ROW_SPACING

# consecutive rejected candidates after which a porosity counts as unreachable
MAX_REJECTIONS = 20000


@dataclass
class Voids:
    """The voids of a target, indexed by *target site* (row * n_cols + col, rows from 0).

    centre_x, centre_y, diameter: per void (m); removed: [n_sites] bool; owner: [n_sites] int32
    (void number, -1 where present); rim: rim sites of all voids, void by void, each void's in
    order of rest angle around its centre; rim_start: offsets into ``rim`` [n_voids + 1];
    porosity: removed / all sites, exactly.
    """

    centre_x: np.ndarray
    centre_y: np.ndarray
    diameter: np.ndarray
    removed: np.ndarray
    owner: np.ndarray
    rim: np.ndarray
    rim_start: np.ndarray
    porosity: float

    @property
    def n_voids(self) -> int:
        return self.centre_x.size


def streams(seed: int):
    """Independent generators for voids, grains and bond disorder."""
    return [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3)]


def _neighbour_cols(r: int, c: np.ndarray, n_cols: int):
    """Lattice neighbours of sites (r, c): [(row, cols)], periodic in columns."""
    cc = (c + 1, c) if r & 1 else (c, c - 1)
    return [
        (r, (c - 1) % n_cols),
        (r, (c + 1) % n_cols),
        (r - 1, cc[0] % n_cols),
        (r - 1, cc[1] % n_cols),
        (r + 1, cc[0] % n_cols),
        (r + 1, cc[1] % n_cols),
    ]


def circle_sites(xc, yc, diameter, n_rows, n_cols, d):
    """Target sites whose centres lie inside a circle, wrapping in y: (rows, cols) arrays."""
    rows, cols = [], []
    for r, c in _circle(xc, yc, diameter, n_rows, n_cols, d):
        rows.append(r)
        cols.append(c)
    return np.array(rows, np.int64), np.array(cols, np.int64)


def _circle(xc, yc, diameter, n_rows, n_cols, d):
    """The sites of :func:`circle_sites` one by one, (row, col), in its order."""
    h = ROW_SPACING * d
    r2 = (0.5 * diameter) ** 2
    r_lo = max(0, math.ceil((xc - 0.5 * diameter) / h))
    r_hi = min(n_rows - 1, math.floor((xc + 0.5 * diameter) / h))
    # a void holds tens of sites: plain Python beats numpy's per-call cost (the same IEEE
    # operations, in the same order, as the arrays' were)
    for r in range(r_lo, r_hi + 1):
        dx2 = (r * h - xc) ** 2
        if dx2 >= r2:
            continue
        half = math.sqrt(r2 - dx2)
        shift = 0.5 * (r & 1)
        c_lo = math.ceil((yc - half) / d - shift)
        c_hi = math.floor((yc + half) / d - shift)
        for c in range(c_lo, c_hi + 1):
            # strict inside: the boundary itself stays
            dy = (c + shift) * d - yc
            if dx2 + dy * dy < r2:
                yield r, c % n_cols


# lognormal sigma: 5 already spreads diameters by e^5 ~ 150 within one sigma
MAX_SPREAD = 5.0


def place_voids(
    porosity: float,
    diameter: float,
    spread: float,
    n_rows: int,
    n_cols: int,
    d: float,
    rng: np.random.Generator,
) -> Voids:
    """Random sequential addition of voids to the target porosity (within half a void)."""
    owner, cx, cy, dia = _place(porosity, diameter, spread, n_rows, n_cols, d, rng)
    rim, rim_start = _rims(owner, np.array(cx), np.array(cy), n_rows, n_cols, d)
    return Voids(
        centre_x=np.array(cx),
        centre_y=np.array(cy),
        diameter=np.array(dia),
        removed=owner >= 0,
        owner=owner,
        rim=rim,
        rim_start=rim_start,
        porosity=float(np.count_nonzero(owner >= 0) / (n_rows * n_cols)),
    )


def removed_sites(
    porosity: float,
    diameter: float,
    spread: float,
    n_rows: int,
    n_cols: int,
    d: float,
    rng: np.random.Generator,
) -> int:
    """The number of sites :func:`place_voids` removes: the same placement without the rims
    (what ``scene.describe`` counts)."""
    owner = _place(porosity, diameter, spread, n_rows, n_cols, d, rng)[0]
    return int(np.count_nonzero(owner >= 0))


def _place(porosity, diameter, spread, n_rows, n_cols, d, rng):
    """:func:`place_voids`' random sequential addition: (owner [n_sites] int32; the voids'
    centres x, y and diameters, lists)."""
    if spread > MAX_SPREAD:
        raise CaseError(
            "voids.spread",
            f"a lognormal sigma of {spread:g} gives void diameters over {math.exp(spread):.3g} "
            f"times apart; at most {MAX_SPREAD:g} is placed",
        )
    h = ROW_SPACING * d
    length, width = (n_rows - 1) * h, n_cols * d
    n_sites = n_rows * n_cols
    owner = np.full((n_rows, n_cols), -1, np.int32)
    blocked = np.zeros((n_rows, n_cols), bool)
    blocked[0, :] = blocked[-1, :] = True
    taken = memoryview(blocked.reshape(-1))  # blocked, read site by site (numpy writes it)
    mean_sites = math.pi * diameter**2 / 4 / (ROW_SPACING * d * d)
    goal = porosity * n_sites
    stop_at = goal - 0.5 * mean_sites
    cx, cy, dia = [], [], []
    removed = 0
    rejections = 0
    while porosity > 0 and removed < stop_at:
        if spread > 0:
            dv = diameter * math.exp(spread * rng.standard_normal() - 0.5 * spread**2)
        else:
            dv = diameter
        xc = rng.uniform(0.5 * dv, length - 0.5 * dv) if length > dv else 0.5 * length
        yc = rng.uniform(0.0, width)
        # the candidate's sites (circle_sites) up to the first blocked one, which refuses it:
        # the test is a conjunction of tests without side effects, so where it stops looking
        # changes nothing (and most candidates of a dense placement stop early)
        rows, cols = [], []
        hit = False
        for r, c in _circle(xc, yc, dv, n_rows, n_cols, d):
            if taken[r * n_cols + c]:
                hit = True
                break
            rows.append(r)
            cols.append(c)
        ok = (
            not hit
            and len(rows) > 0
            and dv + 2 * d <= width
            and removed + len(rows) <= goal + 0.5 * mean_sites
        )
        if not ok:
            rejections += 1
            if rejections > MAX_REJECTIONS:
                raise CaseError(
                    "voids.porosity",
                    f"{porosity:g} cannot be reached with voids of {diameter:g} m in this "
                    f"sample: random sequential addition stopped at {removed / n_sites:.3f} "
                    f"after {MAX_REJECTIONS} rejected placements in a row (every void keeps one "
                    "intact particle ring to its neighbours and the faces). Lower the porosity "
                    "or use larger voids.",
                )
            continue
        rejections = 0
        rows, cols = np.array(rows, np.int64), np.array(cols, np.int64)
        v = len(cx)
        owner[rows, cols] = v
        blocked[rows, cols] = True
        # its sites' six neighbours (rows 1 .. n_rows - 2 hold its sites: the faces are blocked)
        c0 = cols + (rows & 1)
        c1 = c0 - 1
        c0 %= n_cols
        c1 %= n_cols
        blocked[rows, (cols - 1) % n_cols] = True
        blocked[rows, (cols + 1) % n_cols] = True
        for rr in (rows - 1, rows + 1):
            blocked[rr, c0] = True
            blocked[rr, c1] = True
        removed += rows.size
        cx.append(xc)
        cy.append(yc)
        dia.append(dv)
    return owner.ravel(), cx, cy, dia


def _neighbours(rows: np.ndarray, cols: np.ndarray, n_cols: int):
    """The six lattice neighbours of sites (rows, cols), periodic in columns: (rows, cols) of
    shape [6, n] in the order of ``_neighbour_cols`` (rows outside the grid included)."""
    odd = (rows & 1).astype(bool)
    c0 = np.where(odd, cols + 1, cols)
    c1 = np.where(odd, cols, cols - 1)
    nr = np.stack([rows, rows, rows - 1, rows - 1, rows + 1, rows + 1])
    nc = np.stack([cols - 1, cols + 1, c0, c1, c0, c1]) % n_cols
    return nr, nc


def _rims(owner, cx, cy, n_rows, n_cols, d):
    """Present sites bonded to each void's removed sites, ordered by rest angle (ties: by site).

    The sites of all voids in one pass (each removed site's six neighbours, the present ones
    kept, unique per void), then each void's sorted by angle around its centre."""
    h = ROW_SPACING * d
    width = n_cols * d
    n_voids = cx.size
    sites = np.flatnonzero(owner >= 0)
    nr, nc = _neighbours(sites // n_cols, sites % n_cols, n_cols)
    void = np.broadcast_to(owner[sites], nr.shape)
    inside = (nr >= 0) & (nr < n_rows)
    nb = nr[inside] * n_cols + nc[inside]
    keep = owner[nb] < 0
    n_sites = n_rows * n_cols
    key = np.unique(void[inside][keep].astype(np.int64) * n_sites + nb[keep])
    found = key % n_sites  # per void, ascending
    starts = np.zeros(n_voids + 1, np.int64)
    np.cumsum(np.bincount(key // n_sites, minlength=n_voids), out=starts[1:])
    rims = []
    for v in range(n_voids):
        rim = found[starts[v] : starts[v + 1]]
        rr, cc = rim // n_cols, rim % n_cols
        dx = rr * h - cx[v]
        dy = (cc + 0.5 * (rr & 1)) * d - cy[v]
        dy -= width * np.round(dy / width)
        rims.append(rim[np.argsort(np.arctan2(dy, dx), kind="stable")])
    rim = np.concatenate(rims) if rims else np.zeros(0, np.int64)
    return rim, starts


def polygon_areas(x, y, rim, rim_start, width) -> np.ndarray:
    """Shoelace area of each rim polygon, y unwrapped across the period."""
    out = np.zeros(rim_start.size - 1)
    for v in range(out.size):
        idx = rim[rim_start[v] : rim_start[v + 1]]
        if idx.size < 3:
            out[v] = np.nan
            continue
        px, py = x[idx], y[idx]
        if width > 0:
            dy = py - py[0]
            py = py[0] + dy - width * np.round(dy / width)
        out[v] = 0.5 * abs(np.dot(px, np.roll(py, -1)) - np.dot(py, np.roll(px, -1)))
    return out


def grain_ids(
    size: float, n_rows: int, n_cols: int, d: float, rng: np.random.Generator
) -> np.ndarray:
    """Voronoi grain of each target site [n_sites]: nearest of area / size^2 uniform seeds (the
    lowest-numbered of equally near ones), y periodic.

    The seeds are binned in cells at least ``size`` wide; each site looks at the seeds of the
    cells around its own, ring by ring, until no seed further out can be nearer than the
    nearest found (``nearest_seed``): linear in the sites, where every seed for every site was
    their product."""
    h = ROW_SPACING * d
    length, width = max((n_rows - 1) * h, h), n_cols * d
    n_grains = max(1, round(length * width / size**2))
    sx = rng.uniform(0.0, length, n_grains)
    sy = rng.uniform(0.0, width, n_grains)
    r = np.repeat(np.arange(n_rows), n_cols)
    c = np.tile(np.arange(n_cols), n_rows)
    x = r * h
    y = (c + 0.5 * (r & 1)) * d
    return nearest_seed(x, y, sx, sy, length, width, size).astype(np.int32)


def nearest_seed(x, y, sx, sy, length, width, size):
    """Index of the nearest seed (sx, sy) of each point (x, y), distances periodic in y (period
    ``width``) and measured as ``dx^2 + dy^2`` with dy the nearest image; the lowest index of
    equally near seeds, as ``argmin`` over all of them gives."""
    n_x = max(1, int(length // size))
    n_y = max(1, int(width // size))
    cell_x, cell_y = length / n_x, width / n_y
    reach = min(cell_x, cell_y)  # a seed k cells away (Chebyshev) is at least (k - 1) reach away

    def cells(px, py):
        ix = np.clip((px / cell_x).astype(np.int64), 0, n_x - 1)
        iy = np.clip((py / cell_y).astype(np.int64), 0, n_y - 1)
        return ix, iy

    ix_s, iy_s = cells(sx, sy)
    order = np.argsort(ix_s * n_y + iy_s, kind="stable")  # by cell, then by index
    count = np.bincount(ix_s * n_y + iy_s, minlength=n_x * n_y)
    start = np.cumsum(count) - count
    ix, iy = cells(x, y)
    best = np.full(x.size, -1, np.int64)
    best_d2 = np.full(x.size, np.inf)
    todo = np.arange(x.size)
    ring = 0
    while todo.size:
        for ox in range(-ring, ring + 1):
            for oy in range(-ring, ring + 1):
                if max(abs(ox), abs(oy)) != ring:
                    continue
                cx = ix[todo] + ox
                inside = (cx >= 0) & (cx < n_x)
                p = todo[inside]
                cell = cx[inside] * n_y + (iy[p] + oy) % n_y
                k = 0
                while p.size:
                    has = count[cell] > k
                    p, cell = p[has], cell[has]
                    seed = order[start[cell] + k]
                    dx = x[p] - sx[seed]
                    dy = y[p] - sy[seed]
                    dy -= width * np.round(dy / width)
                    d2 = dx * dx + dy * dy
                    better = (d2 < best_d2[p]) | ((d2 == best_d2[p]) & (seed < best[p]))
                    best[p[better]] = seed[better]
                    best_d2[p[better]] = d2[better]
                    k += 1
        # every seed not yet seen is at least ring * reach away (and none is left once the
        # rings cover the grid); the margin covers the rounding of d2
        if ring >= max(n_x, n_y):
            break
        todo = todo[~(best_d2[todo] < (ring * reach) ** 2 * (1 - 1e-9))]
        ring += 1
    return best


def weibull_factors(modulus: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """Weibull factors of modulus m with mean 1: (-ln U)^(1/m) / Gamma(1 + 1/m)."""
    u = rng.random(n)
    return (-np.log1p(-u)) ** (1.0 / modulus) / math.gamma(1.0 + 1.0 / modulus)


@dataclass
class Microstructure:
    """What the seed drew: voids (or None), grain of each site (or None), bond factors."""

    first_target: int  # lattice index of target site 0
    present: np.ndarray  # [n] bool
    bond_factor: np.ndarray | None  # [3n] factor on E_b (grain boundaries, Weibull)
    voids: Voids | None = None
    grain: np.ndarray | None = None  # [n] int32, -1 in the flyer
    boundary_bonds: int = 0


def build_microstructure(case, n_rows, n_cols, d, first_target, lat) -> Microstructure:
    """Voids, grains and disorder of the target, from the case's seed."""
    n = lat.n_particles
    rng_voids, rng_grains, rng_weibull = streams(case["seed"])
    present = np.ones(n, bool)
    factor = None
    voids = grain = None
    n_boundary = 0
    v = case["voids"]
    # the target's sites: [first_target, end) (rows of a trap plate may follow)
    end = first_target + n_rows * n_cols
    if v["porosity"] > 0:
        voids = place_voids(v["porosity"], v["diameter"], v["spread"], n_rows, n_cols, d, rng_voids)
        present[first_target:end] = ~voids.removed
    i, j = lat.bond_i, lat.bond_j
    in_target = (i >= first_target) & (j >= first_target) & (i < end) & (j < end)
    g = case["grains"]
    if g["size"] > 0:
        grain = np.full(n, -1, np.int32)
        grain[first_target:end] = grain_ids(g["size"], n_rows, n_cols, d, rng_grains)
        boundary = in_target & lat.bond_exists & (grain[i] != grain[j])
        n_boundary = int(np.count_nonzero(boundary & present[i] & present[j]))
        factor = np.ones(lat.n_slots)
        factor[boundary] = g["boundary_strength"]
    m = case["fracture"]["weibull_modulus"]
    if m > 0:
        factor = np.ones(lat.n_slots) if factor is None else factor
        factor[in_target] *= weibull_factors(m, int(np.count_nonzero(in_target)), rng_weibull)
    return Microstructure(first_target, present, factor, voids, grain, n_boundary)
