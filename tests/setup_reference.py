"""The set-up's algorithms as they were before issue 22 made them linear in the scene: the
references that tests/test_setup_linear.py compares the new ones against, result for result.

Copied from lsmstudy/model/microstructure.py, run/diagnostics.py and model/stability.py at
45974ce (quadratic in the voids: a scan of every site or bond per void).
"""

import math

import numpy as np

from lsmstudy.model.case import CaseError
from lsmstudy.model.lattice import ROW_SPACING
from lsmstudy.model.microstructure import MAX_REJECTIONS, MAX_SPREAD, Voids, _neighbour_cols
from lsmstudy.model.stability import _radius


def circle_sites_reference(xc, yc, diameter, n_rows, n_cols, d):
    """Target sites whose centres lie inside a circle, wrapping in y: (rows, cols) arrays."""
    h = ROW_SPACING * d
    r2 = (0.5 * diameter) ** 2
    r_lo = max(0, math.ceil((xc - 0.5 * diameter) / h))
    r_hi = min(n_rows - 1, math.floor((xc + 0.5 * diameter) / h))
    rows, cols = [], []
    for r in range(r_lo, r_hi + 1):
        dx2 = (r * h - xc) ** 2
        if dx2 >= r2:
            continue
        half = math.sqrt(r2 - dx2)
        shift = 0.5 * (r & 1)
        c_lo = math.ceil((yc - half) / d - shift)
        c_hi = math.floor((yc + half) / d - shift)
        c = np.arange(c_lo, c_hi + 1)
        # strict inside: the boundary itself stays
        dy = (c + shift) * d - yc
        c = c[dx2 + dy * dy < r2]
        rows.append(np.full(c.size, r))
        cols.append(c % n_cols)
    if not rows:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(rows), np.concatenate(cols)


def place_voids_reference(
    porosity: float,
    diameter: float,
    spread: float,
    n_rows: int,
    n_cols: int,
    d: float,
    rng: np.random.Generator,
) -> Voids:
    """Random sequential addition of voids to the target porosity (within half a void)."""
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
        rows, cols = circle_sites_reference(xc, yc, dv, n_rows, n_cols, d)
        ok = (
            rows.size > 0
            and dv + 2 * d <= width
            and not blocked[rows, cols].any()
            and removed + rows.size <= goal + 0.5 * mean_sites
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
        v = len(cx)
        owner[rows, cols] = v
        blocked[rows, cols] = True
        for r in np.unique(rows):
            cr = cols[rows == r]
            for rr, cc in _neighbour_cols(int(r), cr, n_cols):
                if 0 <= rr < n_rows:
                    blocked[rr, cc] = True
        removed += rows.size
        cx.append(xc)
        cy.append(yc)
        dia.append(dv)
    owner = owner.ravel()
    rim, rim_start = rims_reference(owner, np.array(cx), np.array(cy), n_rows, n_cols, d)
    return Voids(
        centre_x=np.array(cx),
        centre_y=np.array(cy),
        diameter=np.array(dia),
        removed=owner >= 0,
        owner=owner,
        rim=rim,
        rim_start=rim_start,
        porosity=float(np.count_nonzero(owner >= 0) / n_sites),
    )


def rims_reference(owner, cx, cy, n_rows, n_cols, d):
    """Present sites bonded to each void's removed sites, ordered by rest angle."""
    h = ROW_SPACING * d
    width = n_cols * d
    rims, starts = [], [0]
    grid = owner.reshape(n_rows, n_cols)
    for v in range(cx.size):
        sites = np.flatnonzero(owner == v)
        rows, cols = sites // n_cols, sites % n_cols
        found = set()
        for r in np.unique(rows):
            for rr, cc in _neighbour_cols(int(r), cols[rows == r], n_cols):
                if 0 <= rr < n_rows:
                    for c in cc[grid[rr, cc] < 0]:
                        found.add(rr * n_cols + int(c))
        rim = np.array(sorted(found), np.int64)
        rr, cc = rim // n_cols, rim % n_cols
        dx = rr * h - cx[v]
        dy = (cc + 0.5 * (rr & 1)) * d - cy[v]
        dy -= width * np.round(dy / width)
        rim = rim[np.argsort(np.arctan2(dy, dx), kind="stable")]
        rims.append(rim)
        starts.append(starts[-1] + rim.size)
    rim = np.concatenate(rims) if rims else np.zeros(0, np.int64)
    return rim, np.array(starts, np.int64)


def void_rim_bonds_reference(sim):
    """VoidRims' (bonds, bond_start) as before: per void, a scan of every bond."""
    sc = sim.scene
    lat = sc.lattice
    voids = sc.microstructure.voids
    rim = voids.rim - lat.row_start * lat.n_cols
    n = lat.n_particles
    i, j = lat.bond_i, lat.bond_j
    bonds, start = [], [0]
    on_rim = np.zeros(n, bool)
    for v in range(voids.n_voids):
        idx = rim[voids.rim_start[v] : voids.rim_start[v + 1]]
        on_rim[:] = False
        on_rim[idx] = True
        b = np.flatnonzero(sim.target_bond & (on_rim[i] | on_rim[j]))
        bonds.append(b)
        start.append(start[-1] + b.size)
    bonds = np.concatenate(bonds) if bonds else np.zeros(0, np.int64)
    return bonds, np.array(start)


def damped_limit_reference(kt, ct, gamma, to_dt, undamped):
    """stability._damped_limit as before: every bisection step on every wavevector."""
    lo, hi = 0.0, undamped
    while hi - lo > 1e-6 * undamped:
        mid = 0.5 * (lo + hi)
        if _radius(kt, ct, mid * to_dt, gamma) <= 1.0 + 1e-6:
            lo = mid
        else:
            hi = mid
    return lo


def slab_flags_reference(slab, n_slabs, counted, whole, dominant, in_rear):
    """assess's (severed, in_rear_slab) as before: a pass over the rows per slab."""
    severed = np.zeros(n_slabs, bool)
    in_rear_slab = np.ones(n_slabs, bool)
    for q in range(n_slabs):
        r = (slab == q) & counted
        pieces = np.unique(dominant[r & whole])
        severed[q] = bool(np.any(~whole[r]) or pieces.size > 1)
        in_rear_slab[q] = bool(np.all(in_rear[r]))
    return severed, in_rear_slab


def grain_ids_reference(
    size: float, n_rows: int, n_cols: int, d: float, rng: np.random.Generator
) -> np.ndarray:
    """microstructure.grain_ids as before: every seed's distance for every site."""
    h = ROW_SPACING * d
    length, width = max((n_rows - 1) * h, h), n_cols * d
    n_grains = max(1, round(length * width / size**2))
    sx = rng.uniform(0.0, length, n_grains)
    sy = rng.uniform(0.0, width, n_grains)
    r = np.repeat(np.arange(n_rows), n_cols)
    c = np.tile(np.arange(n_cols), n_rows)
    x = r * h
    y = (c + 0.5 * (r & 1)) * d
    out = np.empty(x.size, np.int32)
    chunk = max(1, 2_000_000 // n_grains)
    for s in range(0, x.size, chunk):
        dx = x[s : s + chunk, None] - sx[None, :]
        dy = y[s : s + chunk, None] - sy[None, :]
        dy -= width * np.round(dy / width)
        out[s : s + chunk] = np.argmin(dx * dx + dy * dy, axis=1)
    return out
