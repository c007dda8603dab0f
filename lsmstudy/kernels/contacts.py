"""Contacts between particles that touch without an intact bond (MODEL.md section 5).

Normal: F_n = k_n (l - d) for l < d (repulsive only). Friction: regularised Coulomb on the
slip v_t = (v_j - v_i) . t - (d/2)(omega_i + omega_j),
    F_t = mu |F_n| v_t / max(|v_t|, v_eps),  |F_t| <= 1/2 m_eff |v_t| / dt  (m_eff = m/6),
force +F_t t on i, -F_t t on j, torque +(d/2) F_t on both; its power -F_t v_t <= 0.

Only candidates (particles short of a full set of intact bonds) can meet a particle they are not
bonded to. Pairs of candidates closer than d + skin form the pair list; it is rebuilt when a
candidate has moved more than skin/2 since the last build. y is periodic with the minimum image
when width > 0.

Every pass over the pairs runs on all threads and gives the same bits on any number of them.
A rebuild sorts the candidates into cells of at least the cutoff, in strips along the depth x,
and lists the pairs strip by strip: a pair of strip s joins a candidate of strip s to one of
strip s or s + 1. The force pass then runs the even strips in parallel, then the odd ones, so
that no two threads write one particle and each particle's forces are added in a fixed order;
sums (the contacts' strain energy, the friction power) are made per strip and added in strip
order. Pairs of bonds broken since the rebuild follow the strips and are done serially; when
they pass a quarter of the list (and 1,024) the next step rebuilds it.
"""

import math

import numba as nb
import numpy as np

from lsmstudy.kernels.bonds import slot_vector
from lsmstudy.kernels.jit import JIT
from lsmstudy.kernels.state import N_CAND, N_MAIN, N_PAIRS, N_STRIPS, ROOM

# the strips' tasks are dealt out in SPREAD interleaved sets: a static schedule hands each of
# T threads (T dividing SPREAD) a block of sets, so every thread gets strips from the whole depth
# rather than a run of neighbours (the crushed strips near the impact face would go to one)
SPREAD = 16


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


@nb.njit(inline="always", **JIT)
def _stencil_cell(cx, cy, ox, oy, ncy, periodic, n_cells):
    """The cell (cx + ox, cy + oy) that a strip's search visits from cell (cx, cy), or -1 where
    there is none: ox 0 or 1 (this strip and the next), oy -1 to 1, wrapped in y when
    ``periodic``, only oy = 0 when the strip is one cell across. ``_strip_pairs`` and the bound
    on its pairs, ``_strip_room``, walk the same cells."""
    if (cx + ox) * ncy >= n_cells or (ncy == 1 and oy != 0):
        return -1
    uy = cy + oy
    if periodic:
        uy = uy % ncy
    elif uy < 0 or uy >= ncy:
        return -1
    return (cx + ox) * ncy + uy


@nb.njit(**JIT)
def _strip_pairs(cx, ncy, periodic, head, xs, ys, ids, bond_j, state, width, cut2, pi, pj, at):
    """The pairs of strip cx: unbonded candidates nearer than the cutoff with the first in
    strip cx and the second in cx (later in the cell order) or in cx + 1.

    Cells are cx-major (cell = cx * ncy + cy); xs, ys, ids are the candidates in cell order.
    Writes the pairs from index ``at``; returns how many there are.
    """
    n = 0
    n_cells = head.shape[0] - 1
    for cy in range(ncy):
        c = cx * ncy + cy
        for a in range(head[c], head[c + 1]):
            xa = xs[a]
            ya = ys[a]
            p = ids[a]
            for ox in range(2):
                for oy in range(-1, 2):
                    u = _stencil_cell(cx, cy, ox, oy, ncy, periodic, n_cells)
                    if u < 0:
                        continue
                    lo = head[u]
                    if ox == 0:
                        # within the strip each pair once: later cells, later in this cell
                        if u < c:
                            continue
                        if u == c:
                            lo = a + 1
                    for b in range(lo, head[u + 1]):
                        dx = xs[b] - xa
                        dy = min_image(ys[b] - ya, width)
                        if dx * dx + dy * dy >= cut2:
                            continue
                        r = ids[b]
                        if bonded(p, r, bond_j, state):
                            continue
                        pi[at + n] = p
                        pj[at + n] = r
                        n += 1
    return n


@nb.njit(**JIT)
def _set_refs(cand, n_cand, x, y, ref_x, ref_y):
    for q in range(n_cand):
        p = cand[q]
        ref_x[p] = x[p]
        ref_y[p] = y[p]


@nb.njit(**JIT)
def _strip_room(cx, ncy, periodic, head):
    """An upper bound on the pairs of strip cx: each candidate of its cells times the candidates
    of the cells ``_strip_pairs`` searches for it."""
    n = 0
    n_cells = head.shape[0] - 1
    for cy in range(ncy):
        c = cx * ncy + cy
        near = 0
        for ox in range(2):
            for oy in range(-1, 2):
                u = _stencil_cell(cx, cy, ox, oy, ncy, periodic, n_cells)
                if u >= 0:
                    near += head[u + 1] - head[u]
        n += (head[c + 1] - head[c]) * near
    return n


@nb.njit(parallel=True, **JIT)
def _search(ncx, ncy, periodic, head, xs, ys, ids, bond_j, state, width, cut2, pi, pj, room, found):
    """found[t] = the pairs of strip t (``_strip_pairs``), written from pi[room[t]]; the strips
    in parallel, each in its fixed order."""
    for t in nb.prange(ncx):
        found[t] = _strip_pairs(
            cx=np.int64(t),  # one compile: numba types the index int64, in the gufunc uint64
            ncy=ncy,
            periodic=periodic,
            head=head,
            xs=xs,
            ys=ys,
            ids=ids,
            bond_j=bond_j,
            state=state,
            width=width,
            cut2=cut2,
            pi=pi,
            pj=pj,
            at=room[t],
        )


# serial but for the search (``_search``): the rest is a few passes over the candidates, and
# each prange of it was a gufunc to compile (with numba's parfor passes over the whole
# function) for every kernel that links this one (benchmarks/README.md, the compile profile)
@nb.njit(**JIT)
def build_pairs(pairs, particles, slots, width, cutoff):
    """Fill the pair buffers of ``pairs`` (Contacts) with unbonded candidate pairs nearer than
    ``cutoff``, strip by strip (strips of the depth x at least a cutoff wide).

    Returns (pairs found, strips); where there are more pairs than the buffers hold, nothing of
    ``pairs`` is changed, and the caller grows the buffers and calls again; where the search's
    scratch (room_i, room_j) is too small, it returns -1 pairs with counts[ROOM] set. Otherwise
    it records each candidate's position in ref_x/ref_y for the skin test. The strips are
    searched in parallel (``_search``), each in a fixed order, so the list is the same on any
    number of threads.
    """
    cand, ref_x, ref_y, pair_i, pair_j = (
        pairs.cand,
        pairs.ref_x,
        pairs.ref_y,
        pairs.pair_i,
        pairs.pair_j,
    )
    strip_start = pairs.strip_start
    n_cand = pairs.counts[N_CAND]
    x, y = particles.x, particles.y
    bond_j, state = slots.bond_j, slots.state
    cap = pair_i.shape[0]
    if n_cand < 2:
        _set_refs(cand, n_cand, x, y, ref_x, ref_y)
        strip_start[0] = 0
        strip_start[1] = 0
        return 0, 1
    cut2 = cutoff * cutoff
    # the candidates' extent, in blocks (a min and a max: any order is exact)
    n_blocks = (n_cand + 1023) // 1024
    box = np.empty((n_blocks, 4))
    for blk in range(n_blocks):
        b_xlo = np.inf
        b_xhi = -np.inf
        b_ylo = np.inf
        b_yhi = -np.inf
        for q in range(blk * 1024, min(n_cand, (blk + 1) * 1024)):
            p = cand[q]
            b_xlo = min(b_xlo, x[p])
            b_xhi = max(b_xhi, x[p])
            yy = y[p] - width * math.floor(y[p] / width) if width > 0.0 else y[p]
            b_ylo = min(b_ylo, yy)
            b_yhi = max(b_yhi, yy)
        box[blk, 0] = b_xlo
        box[blk, 1] = b_xhi
        box[blk, 2] = b_ylo
        box[blk, 3] = b_yhi
    x_lo = box[:, 0].min()
    x_hi = box[:, 1].max()
    y_lo = box[:, 2].min()
    y_hi = box[:, 3].max()
    max_strips = strip_start.shape[0] - 1
    # a state that has blown up (inf or NaN positions) must not index outside the cells: the
    # float is bounded before it becomes an int (int(NaN) is undefined), the loop's checks then
    # stop the run and say why
    span = (x_hi - x_lo) / cutoff
    if not span < max_strips:
        span = max_strips
    ncx = max(1, int(span))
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
        cell[q] = _cell_index((x[p] - x_lo) / sx, ncx) * ncy + _cell_index((yy - y_lo) / sy, ncy)
    for q in range(n_cand):
        head[cell[q] + 1] += 1
    for c in range(n_cells):
        head[c + 1] += head[c]
    fill = head[:-1].copy()
    xs = np.empty(n_cand)
    ys = np.empty(n_cand)
    ids = np.empty(n_cand, np.int64)
    for q in range(n_cand):
        p = cand[q]
        a = fill[cell[q]]
        fill[cell[q]] += 1
        xs[a] = x[p]
        ys[a] = y[p]
        ids[a] = p
    # one search: each strip writes into its own room, sized by the candidates its cells and
    # their neighbours hold, and the lists are then packed strip after strip
    room = np.zeros(ncx + 1, np.int64)
    for t in range(ncx):
        room[t + 1] = _strip_room(t, ncy, periodic, head)
    for t in range(ncx):
        room[t + 1] += room[t]
    if room[ncx] > pairs.room_i.shape[0]:
        pairs.counts[ROOM] = room[ncx]
        return -1, ncx  # nothing of pairs but counts[ROOM] is changed
    tmp_i = pairs.room_i
    tmp_j = pairs.room_j
    found = np.zeros(ncx, np.int64)
    _search(
        ncx, ncy, periodic, head, xs, ys, ids, bond_j, state, width, cut2, tmp_i, tmp_j, room, found
    )
    start = np.zeros(ncx + 1, np.int64)
    for t in range(ncx):
        start[t + 1] = start[t] + found[t]
    n = start[ncx]
    if n > cap:
        return n, ncx  # nothing of pairs is changed
    for t in range(ncx):
        for q in range(found[t]):
            pair_i[start[t] + q] = tmp_i[room[t] + q]
            pair_j[start[t] + q] = tmp_j[room[t] + q]
    for t in range(ncx + 1):  # a loop: a serial slice assignment compiles its shape error
        strip_start[t] = start[t]
    _set_refs(cand, n_cand, x, y, ref_x, ref_y)
    return n, ncx


@nb.njit(parallel=True, **JIT)
def skin_exceeded(cand, n_cand, x, y, ref_x, ref_y, half_skin):
    """True when a candidate has moved more than half the skin since the last rebuild (blocks
    of candidates in parallel; an 'any', so the same answer on any number of threads)."""
    h2 = half_skin * half_skin
    n_blocks = (n_cand + 1023) // 1024
    moved = np.zeros(n_blocks, np.bool_)
    for blk in nb.prange(n_blocks):
        for q in range(blk * 1024, min(n_cand, (blk + 1) * 1024)):
            p = cand[q]
            dx = x[p] - ref_x[p]
            dy = y[p] - ref_y[p]
            if dx * dx + dy * dy > h2:
                moved[blk] = True
                break
    return moved.any()


@nb.njit(inline="always", **JIT)
def _cell_index(f, n):
    """int(f) bounded to 0..n-1, NaN to 0 (a blown-up state stays inside the cells)."""
    if not f > 0.0:
        return 0
    if f >= n - 1:
        return n - 1
    return int(f)


@nb.njit(inline="always", **JIT)
def friction_cap(mass, dt):
    """1/2 m_eff / dt with m_eff = m / 6: the no-overshoot cap is |F_t| <= this * |v_t|."""
    return 0.5 * (mass / 6.0) / dt


@nb.njit(inline="always", **JIT)
def flyer_pairs(consts):
    """What a contact with a particle of a flyer of another material needs (Constants k):
    (flyer_end, the flyer's k_n, the interface's k_n, the friction caps of a flyer-flyer and of
    a flyer-target pair: that of the lighter particle)."""
    return (
        consts.flyer_end,
        consts.flyer_k_n,
        consts.interface_k_n,
        friction_cap(consts.flyer_mass, consts.dt),
        friction_cap(min(consts.mass, consts.flyer_mass), consts.dt),
    )


@nb.njit(inline="always", **JIT)
def pair_springs(i, j, k_n, ft_cap, fl):
    """(normal stiffness, friction cap) of a contact between particles i and j: the target's
    (k_n, ft_cap) unless one is a particle of a flyer of another material (fl: ``flyer_pairs``)."""
    fe = fl[0]
    if i >= fe and j >= fe:
        return k_n, ft_cap
    if i < fe and j < fe:
        return fl[1], fl[3]
    return fl[2], fl[4]


@nb.njit(inline="always", **JIT)
def _contact(q, pair_i, pair_j, pair_ft, x, y, vx, vy, om, fx, fy, tq, k_t, d, width, mu, v_eps,
             cap_t, fl, rotation):  # fmt: skip
    """Forces of pair q on both ends; stores its tangential force; returns (its strain energy,
    its squared length). k_t, cap_t: the target's stiffness and friction cap; fl: the flyer's
    (``flyer_pairs``)."""
    i = pair_i[q]
    j = pair_j[q]
    k_n, ft_cap = pair_springs(i, j, k_t, cap_t, fl)
    rx = x[j] - x[i]
    ry = min_image(y[j] - y[i], width)
    l2 = rx * rx + ry * ry
    pair_ft[q] = 0.0
    if l2 >= d * d:
        return 0.0, l2
    l = math.sqrt(l2)
    nx = rx / l
    ny = ry / l
    fn = k_n * (l - d)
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
    return 0.5 * k_n * (l - d) * (l - d), l2


@nb.njit(parallel=True, **JIT)
def _contact_strips(pairs, particles, consts, ft_cap, rotation):
    """The strip-ordered pairs' forces, strips of one parity at a time in parallel; each strip's
    strain energy in pairs.strip_part and smallest squared pair distance in pairs.strip_min.

    A pair of strip s joins a candidate of strip s to one of s or s + 1 (as of the rebuild), so
    strips two apart write different particles: no atomics, and each particle's forces are added
    in a fixed order (the even strip's pairs, then the odd one's), whatever the threads.
    """
    pair_i, pair_j, pair_ft, strip_start, part, low = (
        pairs.pair_i,
        pairs.pair_j,
        pairs.pair_ft,
        pairs.strip_start,
        pairs.strip_part,
        pairs.strip_min,
    )
    x, y, vx, vy, om = particles.x, particles.y, particles.vx, particles.vy, particles.omega
    fx, fy, tq = particles.fx, particles.fy, particles.tau
    k_n, d, width, mu, v_eps = consts.k_n, consts.l0, consts.y_period, consts.mu, consts.v_eps
    fl = flyer_pairs(consts)
    n_strips = pairs.counts[N_STRIPS]
    for parity in range(2):
        m = (n_strips - parity + 1) // 2
        block = (m + SPREAD - 1) // SPREAD
        for e in nb.prange(block * SPREAD):
            t = e % block * SPREAD + e // block
            if t >= m:
                continue
            s = 2 * t + parity
            u = 0.0
            m2 = np.inf
            for q in range(strip_start[s], strip_start[s + 1]):
                du, l2 = _contact(
                    q=q,
                    pair_i=pair_i,
                    pair_j=pair_j,
                    pair_ft=pair_ft,
                    x=x,
                    y=y,
                    vx=vx,
                    vy=vy,
                    om=om,
                    fx=fx,
                    fy=fy,
                    tq=tq,
                    k_t=k_n,
                    d=d,
                    width=width,
                    mu=mu,
                    v_eps=v_eps,
                    cap_t=ft_cap,
                    fl=fl,
                    rotation=rotation,
                )
                u += du
                m2 = min(m2, l2)
            part[s] = u
            low[s] = m2


@nb.njit(**JIT)
def accumulate_contact_forces(pairs, particles, consts, ft_cap, rotation):
    """Add contact forces; store each pair's tangential force in pair_ft (0 when apart).

    ft_cap is 1/2 m_eff / dt: |F_t| <= ft_cap |v_t|. Returns the contact strain energy, summed
    strip by strip in order, then over the pairs added since the rebuild (serial). The result
    is the same to the bit on any number of threads. pairs.strip_min[:n_strips + 1] holds the
    smallest squared pair distances (the validity guard's).
    """
    counts = pairs.counts
    n_strips = counts[N_STRIPS]
    _contact_strips(pairs, particles, consts, ft_cap, rotation)
    u = 0.0
    for s in range(n_strips):
        u += pairs.strip_part[s]
    pair_i, pair_j, pair_ft = pairs.pair_i, pairs.pair_j, pairs.pair_ft
    x, y, vx, vy, om = particles.x, particles.y, particles.vx, particles.vy, particles.omega
    fx, fy, tq = particles.fx, particles.fy, particles.tau
    m2 = np.inf
    fl = flyer_pairs(consts)
    for q in range(counts[N_MAIN], counts[N_PAIRS]):
        du, l2 = _contact(
            q=q,
            pair_i=pair_i,
            pair_j=pair_j,
            pair_ft=pair_ft,
            x=x,
            y=y,
            vx=vx,
            vy=vy,
            om=om,
            fx=fx,
            fy=fy,
            tq=tq,
            k_t=consts.k_n,
            d=consts.l0,
            width=consts.y_period,
            mu=consts.mu,
            v_eps=consts.v_eps,
            cap_t=ft_cap,
            fl=fl,
            rotation=rotation,
        )
        u += du
        m2 = min(m2, l2)
    pairs.strip_min[n_strips] = m2
    return u


@nb.njit(inline="always", **JIT)
def _slip_power(q, pair_i, pair_j, pair_ft, x, y, vx, vy, om, d, width, rotation):
    ft = pair_ft[q]
    if ft == 0.0:
        return 0.0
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
    return ft * vt


@nb.njit(parallel=True, **JIT)
def _friction_strips(pairs, particles, consts, rotation):
    pair_i, pair_j, pair_ft, strip_start, part = (
        pairs.pair_i,
        pairs.pair_j,
        pairs.pair_ft,
        pairs.strip_start,
        pairs.strip_part,
    )
    x, y, vx, vy, om = particles.x, particles.y, particles.vx, particles.vy, particles.omega
    d, width = consts.l0, consts.y_period
    m = pairs.counts[N_STRIPS]
    block = (m + SPREAD - 1) // SPREAD
    for e in nb.prange(block * SPREAD):
        s = e % block * SPREAD + e // block
        if s >= m:
            continue
        p = 0.0
        for q in range(strip_start[s], strip_start[s + 1]):
            p += _slip_power(
                q=q,
                pair_i=pair_i,
                pair_j=pair_j,
                pair_ft=pair_ft,
                x=x,
                y=y,
                vx=vx,
                vy=vy,
                om=om,
                d=d,
                width=width,
                rotation=rotation,
            )
        part[s] = p


@nb.njit(**JIT)
def friction_power(pairs, particles, consts, rotation):
    """Dissipated power sum F_t v_t with the particles' velocities (the full-step ones), summed
    strip by strip in order (in parallel), then over the pairs added since the rebuild."""
    counts = pairs.counts
    _friction_strips(pairs, particles, consts, rotation)
    p = 0.0
    for s in range(counts[N_STRIPS]):
        p += pairs.strip_part[s]
    for q in range(counts[N_MAIN], counts[N_PAIRS]):
        p += _slip_power(
            q=q,
            pair_i=pairs.pair_i,
            pair_j=pairs.pair_j,
            pair_ft=pairs.pair_ft,
            x=particles.x,
            y=particles.y,
            vx=particles.vx,
            vy=particles.vy,
            om=particles.omega,
            d=consts.l0,
            width=consts.y_period,
            rotation=rotation,
        )
    return p


@nb.njit(**JIT)
def contact_virial_xx(pairs, particles, consts, slab, n_slabs):
    """Per-slab sum of 1/2 r_x F_i,x over contacts with an end in that slab (friction too)."""
    n_pairs = pairs.counts[N_PAIRS]
    pair_i, pair_j, pair_ft = pairs.pair_i, pairs.pair_j, pairs.pair_ft
    x, y = particles.x, particles.y
    d, width = consts.l0, consts.y_period
    fl = flyer_pairs(consts)
    out = np.zeros(n_slabs)
    for q in range(n_pairs):
        i = pair_i[q]
        j = pair_j[q]
        if slab[i] < 0 and slab[j] < 0:
            continue
        k_n, _ = pair_springs(i, j, consts.k_n, 0.0, fl)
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
def min_separation(slots, pairs, particles, width):
    """Smallest centre distance over intact bonds and contact pairs (the validity guard)."""
    bond_j, bond_image, state = slots.bond_j, slots.bond_image, slots.state
    n_pairs = pairs.counts[N_PAIRS]
    pair_i, pair_j = pairs.pair_i, pairs.pair_j
    x, y = particles.x, particles.y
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
