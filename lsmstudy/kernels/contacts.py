"""Contacts between particles that touch without an intact bond (MODEL.md section 5).

Normal: F_n = k_n (l - d) for l < d (repulsive only). Friction: regularised Coulomb on the
slip v_t = (v_j - v_i) . t - (d/2)(omega_i + omega_j),
    F_t = mu |F_n| v_t / max(|v_t|, v_eps),  |F_t| <= 1/2 m_eff |v_t| / dt  (m_eff = m/6),
force +F_t t on i, -F_t t on j, torque +(d/2) F_t on both; its power -F_t v_t <= 0.

Only candidates (particles short of a full set of intact bonds) can meet a particle they are not
bonded to. Pairs of candidates closer than d + skin form the pair list; it is rebuilt when a
candidate has moved more than skin/2 since the last build. y is periodic with the minimum image
when width > 0.
"""

import math

import numba as nb
import numpy as np

from .bonds import slot_vector
from .jit import JIT
from .state import N_CAND, N_PAIRS


@nb.njit(inline="always", **JIT)
def min_image(dy, width):
    if width > 0.0:
        dy -= width * np.rint(dy / width)
    return dy


@nb.njit(**JIT)
def bonded(i, j, bond_j, state):
    """True when i and j share an intact bond (a forward slot of one of them)."""
    n = state.shape[0] // 3
    for k in range(3):
        if state[k * n + i] == 1 and bond_j[k * n + i] == j:
            return True
        if state[k * n + j] == 1 and bond_j[k * n + j] == i:
            return True
    return False


@nb.njit(**JIT)
def build_pairs(con, par, slots, width, cutoff):
    """Fill the pair buffers of ``con`` (Contacts) with unbonded candidate pairs nearer than
    ``cutoff``.

    Returns the number of pairs found; where that is more than the buffers hold, only the first
    ``cap`` are written and the caller grows the buffers and calls again (nothing else has
    changed). Records each candidate's position in ref_x/ref_y for the skin test.
    """
    cand, ref_x, ref_y, pair_i, pair_j = con.cand, con.ref_x, con.ref_y, con.pair_i, con.pair_j
    n_cand = con.counts[N_CAND]
    x, y = par.x, par.y
    bond_j, state = slots.bond_j, slots.state
    cap = pair_i.shape[0]
    n = 0
    for q in range(n_cand):
        p = cand[q]
        ref_x[p] = x[p]
        ref_y[p] = y[p]
    if n_cand < 2:
        return 0
    cut2 = cutoff * cutoff
    x_lo = np.inf
    x_hi = -np.inf
    y_lo = np.inf
    y_hi = -np.inf
    for q in range(n_cand):
        p = cand[q]
        x_lo = min(x_lo, x[p])
        x_hi = max(x_hi, x[p])
        yy = y[p] - width * math.floor(y[p] / width) if width > 0.0 else y[p]
        y_lo = min(y_lo, yy)
        y_hi = max(y_hi, yy)
    ncx = max(1, int((x_hi - x_lo) / cutoff))
    if width > 0.0:
        ncy = int(width / cutoff)
        periodic = ncy >= 3
        if not periodic:
            ncy = 1
        sy = width / ncy
        y_lo = 0.0
    else:
        ncy = max(1, int((y_hi - y_lo) / cutoff))
        periodic = False
        sy = max((y_hi - y_lo) / ncy, cutoff)
    sx = max((x_hi - x_lo) / ncx, cutoff)
    n_cells = ncx * ncy
    head = np.zeros(n_cells + 1, np.int64)
    cell = np.empty(n_cand, np.int64)
    for q in range(n_cand):
        p = cand[q]
        yy = y[p] - width * math.floor(y[p] / width) if width > 0.0 else y[p]
        cx = min(int((x[p] - x_lo) / sx), ncx - 1)
        cy = min(int((yy - y_lo) / sy), ncy - 1)
        cell[q] = cx * ncy + cy
        head[cell[q] + 1] += 1
    for c in range(n_cells):
        head[c + 1] += head[c]
    fill = head[:-1].copy()
    order = np.empty(n_cand, np.int64)
    for q in range(n_cand):
        order[fill[cell[q]]] = q
        fill[cell[q]] += 1
    for q in range(n_cand):
        p = cand[q]
        c = cell[q]
        cx = c // ncy
        cy = c % ncy
        for ox in range(-1, 2):
            ux = cx + ox
            if ux < 0 or ux >= ncx:
                continue
            for oy in range(-1, 2):
                uy = cy + oy
                if periodic:
                    uy = uy % ncy
                elif uy < 0 or uy >= ncy:
                    continue
                if ncy == 1 and oy != 0:
                    continue
                u = ux * ncy + uy
                for k in range(head[u], head[u + 1]):
                    r = cand[order[k]]
                    if r <= p:
                        continue
                    dx = x[r] - x[p]
                    dy = min_image(y[r] - y[p], width)
                    if dx * dx + dy * dy >= cut2:
                        continue
                    if bonded(p, r, bond_j, state):
                        continue
                    if n < cap:
                        pair_i[n] = p
                        pair_j[n] = r
                    n += 1
    return n


@nb.njit(**JIT)
def skin_exceeded(cand, n_cand, x, y, ref_x, ref_y, half_skin):
    h2 = half_skin * half_skin
    for q in range(n_cand):
        p = cand[q]
        dx = x[p] - ref_x[p]
        dy = y[p] - ref_y[p]
        if dx * dx + dy * dy > h2:
            return True
    return False


@nb.njit(inline="always", **JIT)
def friction_cap(mass, dt):
    """1/2 m_eff / dt with m_eff = m / 6: the no-overshoot cap is |F_t| <= this * |v_t|."""
    return 0.5 * (mass / 6.0) / dt


@nb.njit(**JIT)
def accumulate_contact_forces(con, par, k, ft_cap, rotation):
    """Add contact forces; store each pair's tangential force in pair_ft (0 when apart).

    ft_cap is 1/2 m_eff / dt: |F_t| <= ft_cap |v_t|. Returns the contact strain energy.
    """
    n_pairs = con.counts[N_PAIRS]
    pair_i, pair_j, pair_ft = con.pair_i, con.pair_j, con.pair_ft
    x, y, vx, vy, om = par.x, par.y, par.vx, par.vy, par.omega
    fx, fy, tq = par.fx, par.fy, par.tau
    k_n, d, width, mu, v_eps = k.k_n, k.l0, k.width, k.mu, k.v_eps
    u = 0.0
    for q in range(n_pairs):
        i = pair_i[q]
        j = pair_j[q]
        rx = x[j] - x[i]
        ry = min_image(y[j] - y[i], width)
        l2 = rx * rx + ry * ry
        pair_ft[q] = 0.0
        if l2 >= d * d:
            continue
        l = math.sqrt(l2)
        nx = rx / l
        ny = ry / l
        fn = k_n * (l - d)
        u += 0.5 * k_n * (l - d) * (l - d)
        gx = fn * nx
        gy = fn * ny
        if mu > 0.0:
            vt = (vx[j] - vx[i]) * (-ny) + (vy[j] - vy[i]) * nx
            if rotation:
                vt -= 0.5 * d * (om[i] + om[j])
            ft = mu * abs(fn) * vt / max(abs(vt), v_eps)
            cap = ft_cap * abs(vt)
            if abs(ft) > cap:
                ft = math.copysign(cap, ft)
            pair_ft[q] = ft
            gx -= ft * ny
            gy += ft * nx
            if rotation:
                tq[i] += 0.5 * d * ft
                tq[j] += 0.5 * d * ft
        fx[i] += gx
        fy[i] += gy
        fx[j] -= gx
        fy[j] -= gy
    return u


@nb.njit(**JIT)
def friction_power(con, par, k, rotation):
    """Dissipated power sum F_t v_t with the particles' velocities (the full-step ones)."""
    n_pairs = con.counts[N_PAIRS]
    pair_i, pair_j, pair_ft = con.pair_i, con.pair_j, con.pair_ft
    x, y, vx, vy, om = par.x, par.y, par.vx, par.vy, par.omega
    d, width = k.l0, k.width
    p = 0.0
    for q in range(n_pairs):
        ft = pair_ft[q]
        if ft == 0.0:
            continue
        i = pair_i[q]
        j = pair_j[q]
        rx = x[j] - x[i]
        ry = min_image(y[j] - y[i], width)
        l = math.sqrt(rx * rx + ry * ry)
        nx = rx / l
        ny = ry / l
        vt = (vx[j] - vx[i]) * (-ny) + (vy[j] - vy[i]) * nx
        if rotation:
            vt -= 0.5 * d * (om[i] + om[j])
        p += ft * vt
    return p


@nb.njit(**JIT)
def contact_virial_xx(con, par, k, slab, n_slabs):
    """Per-slab sum of 1/2 r_x F_i,x over contacts with an end in that slab (friction too)."""
    n_pairs = con.counts[N_PAIRS]
    pair_i, pair_j, pair_ft = con.pair_i, con.pair_j, con.pair_ft
    x, y = par.x, par.y
    k_n, d, width = k.k_n, k.l0, k.width
    out = np.zeros(n_slabs)
    for q in range(n_pairs):
        i = pair_i[q]
        j = pair_j[q]
        if slab[i] < 0 and slab[j] < 0:
            continue
        rx = x[j] - x[i]
        ry = min_image(y[j] - y[i], width)
        l2 = rx * rx + ry * ry
        if l2 >= d * d:
            continue
        l = math.sqrt(l2)
        g = rx * (k_n * (l - d) * rx / l - pair_ft[q] * ry / l)
        if slab[i] >= 0:
            out[slab[i]] += 0.5 * g
        if slab[j] >= 0:
            out[slab[j]] += 0.5 * g
    return out


@nb.njit(**JIT)
def min_separation(slots, con, par, width):
    """Smallest centre distance over intact bonds and contact pairs (the validity guard)."""
    bond_j, bond_image, state = slots.bond_j, slots.bond_image, slots.state
    n_pairs = con.counts[N_PAIRS]
    pair_i, pair_j = con.pair_i, con.pair_j
    x, y = par.x, par.y
    n = x.shape[0]
    m2 = np.inf
    for b in range(bond_j.shape[0]):
        if state[b] != 1:
            continue
        _, _, rx, ry = slot_vector(b, n, bond_j, bond_image, x, y, width)
        m2 = min(m2, rx * rx + ry * ry)
    for q in range(max(n_pairs, 0)):
        i = pair_i[q]
        j = pair_j[q]
        rx = x[j] - x[i]
        ry = min_image(y[j] - y[i], width)
        m2 = min(m2, rx * rx + ry * ry)
    return math.sqrt(m2)
