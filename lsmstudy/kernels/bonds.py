"""Intact bonds: normal and shear springs with rotation (MODEL.md sections 3 and 4).

Symbols (per bond slot b from particle i to j; SI):
    r = x_j - x_i (with the periodic image of j), l = |r|, n = r/l, t = (-n_y, n_x)
    alpha = phi - phi0, the turn of r from its rest direction (c0, s0)
    delta_n = l - l0, delta_s = (l0/2) wrap(2 alpha - theta_i - theta_j)
    U = 1/2 k_n delta_n^2 + 1/2 k_s delta_s^2
    F_i = k_n delta_n n + k_s delta_s (l0/l) t,  F_j = -F_i,  tau_i = tau_j = (l0/2) k_s delta_s
    optional dashpot: F_i += gamma ((v_j - v_i) . n) n
Slot b = k n + i points in direction k (0: +y, 1: +30 deg, 2: -30 deg; see ``lattice``).
Bond state: 1 intact, 0 broken or absent, 2 broken in this step (not yet handed to contacts).

The force kernel runs along lattice rows: for each row it computes all slots of one direction
in a loop with contiguous loads (the far ends of a row's slots are a contiguous run of the next
row), which the compiler turns into SIMD code, then a scalar pass fixes the few slots that need
it (a turn too large for the series below, a breaking bond) and the forces are scattered with
contiguous stores. A row's slots touch that row and the next one only, so chunks of whole rows
of one parity never write the same particle and run in parallel without atomics; the chunk
bounds depend on the geometry alone, so results are the same to the bit on any thread count.
"""

import math

import numba as nb
import numpy as np
from numba import types
from numba.extending import overload

from lsmstudy.kernels.jit import JIT

PI = math.pi
TWO_PI = 2.0 * math.pi
SERIES_LIMIT = 0.05  # |sin(alpha)| up to which the asin series below is exact to round-off
# |2 alpha - theta_i - theta_j| up to which the series path takes the angle as it is, with no
# wrap: wrap_angle is the identity there, to the bit. A larger one (3 rad of shear, far past
# any bond's strength, so met only with fracture off) goes to the exact path, which wraps
WRAP_LIMIT = 3.0
SLOT_COS = np.array([0.0, math.cos(math.pi / 6), math.cos(math.pi / 6)])
SLOT_SIN = np.array([1.0, 0.5, -0.5])


@nb.njit(inline="always", **JIT)
def asin_series(s):
    """asin(s) for |s| <= 0.05: odd series through s^13 (truncation below 1e-20 relative)."""
    s2 = s * s
    p = 231.0 / 13312.0
    p = 63.0 / 2816.0 + s2 * p
    p = 35.0 / 1152.0 + s2 * p
    p = 5.0 / 112.0 + s2 * p
    p = 3.0 / 40.0 + s2 * p
    p = 1.0 / 6.0 + s2 * p
    return s * (1.0 + s2 * p)


@nb.njit(inline="always", **JIT)
def wrap_angle(a):
    """Wrap to [-pi, pi) (branch-free, so that row loops vectorise)."""
    return a - TWO_PI * math.floor((a + PI) / TWO_PI)


@nb.njit(inline="always", **JIT)
def rel_angle(sa, ca):
    """atan2(sa, ca): the series where it is exact, libm elsewhere."""
    r = math.sqrt(sa * sa + ca * ca)
    s = sa / r
    if ca > 0.0 and abs(s) <= SERIES_LIMIT:
        return asin_series(s)
    return math.atan2(sa, ca)


@nb.njit(inline="always", **JIT)
def slot_vector(b, n, bond_j, bond_image, x, y, width):
    """(i, j, r_x, r_y) of slot b: its ends and r = x_j - x_i with j's periodic image."""
    i = b % n
    j = bond_j[b]
    return i, j, x[j] - x[i], y[j] + bond_image[b] * width - y[i]


@nb.njit(inline="always", **JIT)
def slot_geometry(b, n, bond_j, bond_image, x, y, th, width, l0, rotation):
    """(rx, ry, l, delta_n, delta_s) of slot b, exact (scalar path)."""
    k = b // n
    i, j, rx, ry = slot_vector(b, n, bond_j, bond_image, x, y, width)
    l = math.sqrt(rx * rx + ry * ry)
    c0 = SLOT_COS[k]
    s0 = SLOT_SIN[k]
    a = 2.0 * rel_angle(c0 * ry - s0 * rx, c0 * rx + s0 * ry)
    if rotation:
        a = wrap_angle(a - th[i] - th[j])
    return rx, ry, l, l - l0, 0.5 * l0 * a


@nb.njit(inline="always", **JIT)
def _pair(rx, ry, thsum, c0, s0, st, k_n, k_s, wn, l0, rotation):
    """Series-path force of one slot: (gx, gy, torque, strain energy, criterion energy, needs
    exact path (outside the series, or a turn past WRAP_LIMIT), 1/l). The criterion energy is
    ``wn E_n + E_s`` with wn = E_s* / E_n* (the two failure energies, docs/model.md section 4):
    with wn = 1 the strain energy's bits.

    Scalars only: an array argument here would cost reference counting on every slot and keep
    the row loops from vectorising. st is 1 for an intact bond, 0 otherwise (a multiplier, not
    a branch, for the same reason).
    """
    # 1e-300 changes no real length but keeps a slot that joins a site to itself (a one-column
    # strip) finite: it is masked by st = 0, and NaN * 0 would not be
    l = math.sqrt(rx * rx + ry * ry + 1e-300)
    il = 1.0 / l
    s = (c0 * ry - s0 * rx) * il
    a = 2.0 * asin_series(s)
    if rotation:
        # no wrap here (see WRAP_LIMIT): the wrap's quotient, floor and integer conversions
        # were the longest stretch of the row loop's dependency chain (benchmarks/README.md)
        a = a - thsum
    ds = 0.5 * l0 * a
    dn = l - l0
    fn = k_n * dn * st
    ft = k_s * ds * l0 * il * st
    dnt = max(dn, 0.0)
    e = (0.5 * k_n * dnt * dnt + 0.5 * k_s * ds * ds) * st
    # the criterion's energy e + (wn - 1) E_n: E_n in another order than e's own term, so the
    # compiler shares no product with e and fuses e's as before; wn = 1 adds an exact zero
    ew = e + (wn - 1.0) * (0.5 * dnt * dnt * k_n) * st
    bad = (c0 * rx + s0 * ry <= 0.0) | (abs(s) > SERIES_LIMIT)
    if rotation:
        bad = bad | (abs(a) > WRAP_LIMIT)
    bad = bad & (st > 0.0)
    gx = (fn * rx - ft * ry) * il
    return gx, (fn * ry + ft * rx) * il, 0.5 * l0 * k_s * ds * st, e, ew, bad, il


@nb.njit(**JIT)
def _run(k, lo, hi, i0, j0, shift, n, x, y, th, vx, vy, state, e_break, sd, k_n, k_s, wn, l0,
         gamma, dt, rotation, damping, gx, gy, gt, ge, gb, gq, gg):  # fmt: skip
    """Slots of direction k for columns lo..hi-1 of a row: i = i0 + c, j = j0 + c.

    gb flags the slots the scalar pass must see: outside the series, or breaking. Returns how
    many there are. With ``damping`` (a compile-time constant, as ``rotation``) gx, gy also
    hold the dashpot's force on the near end, g r with g = gamma ((v_j - v_i) . r) / |r|^2 (on
    the half-step velocities), g goes to sd[b] (last pass's g read first), and gq holds the
    slot's part of the dissipation to book (see ``accumulate_bond_forces``).
    """
    c0 = SLOT_COS[k]
    s0 = SLOT_SIN[k]
    sb = k * n + i0
    n_flag = 0
    for c in range(lo, hi):
        # unsigned indices: numba then emits no negative-index wraparound, whose selects kept
        # the loads and stores of this loop from being contiguous vector moves
        u = np.uint64(c)
        i = np.uint64(i0 + c)
        j = np.uint64(j0 + c)
        b = np.uint64(sb + c)
        st = 1.0 if state[b] == 1 else 0.0
        thsum = th[i] + th[j] if rotation else 0.0
        rx = x[j] - x[i]
        ry = y[j] + shift - y[i]
        fx_, fy_, t_, e_, ew, bad, il = _pair(rx, ry, thsum, c0, s0, st, k_n, k_s, wn, l0, rotation)
        if damping:
            # the dashpot (only row buffers written here: a store to an input array such as sd
            # would need run-time alias checks, and the compiler would not vectorise the loop)
            dvx = vx[j] - vx[i]
            dvy = vy[j] - vy[i]
            dot = dvx * rx + dvy * ry
            g = gamma * dot * (il * il) * st
            fx_ += g * rx
            fy_ += g * ry
            # this force's work on these velocities, and last pass's force's (g in sd) on them
            # at last pass's r = r - dt dv (the drift in between moved the ends by dt v)
            gq[u] = g * dot + sd[b] * ((rx - dt * dvx) * dvx + (ry - dt * dvy) * dvy)
            gg[u] = g
        # branch-free: e_break is infinite where nothing can break
        bad = bad | ((ew >= e_break[b]) & (st > 0.0))
        gx[u] = fx_
        gy[u] = fy_
        if rotation:
            gt[u] = t_
        ge[u] = e_
        gb[u] = bad
        n_flag += bad
    if damping:
        for c in range(lo, hi):
            sd[np.uint64(sb + c)] = gg[np.uint64(c)]
    return n_flag


@nb.njit(**JIT)
def _scatter(lo, hi, j0, gx, gy, gt, fx, fy, tq, rotation):
    for c in range(lo, hi):
        u, j = np.uint64(c), np.uint64(j0 + c)
        fx[j] -= gx[u]
        fy[j] -= gy[u]
    if rotation:
        for c in range(lo, hi):
            tq[np.uint64(j0 + c)] += gt[np.uint64(c)]


@nb.njit(**JIT)
def _slot_columns(k, odd, C):
    """Where the slots of direction k of a row reach: ((lo, hi, offset), (edge, edge offset,
    image)) with j = (row or next row) + offset + c on lo..hi-1, and one wrapping column
    (edge = -1: none). Even rows reach columns c (+30 deg) and c - 1 (-30 deg) of the next
    row, odd rows c + 1 and c."""
    if k == 0 or (k == 1 and odd):
        return 0, C - 1, 1, C - 1, 1 - C, 1
    if k == 2 and not odd:
        return 1, C, -1, 0, C - 1, -1
    return 0, C, 0, -1, 0, 0


@nb.njit(**JIT)
def _direction(k, odd, base, C, n, bond_j, bond_image, x, y, th, vx, vy, fx, fy, tq, state,
               e_break, sd, k_n, k_s, wn, l0, gamma, dt, width, rotation, damping, fracture,
               energy, gx, gy, gt, ge, gb, gq, gg):  # fmt: skip
    """All slots of direction k of one row: forces on both ends.

    Returns (fracture energy, bonds broken, strain energy, smallest squared length, virial sum
    r_x F_x, dashpot sum), the third to fifth over the bonds intact after this pass and only
    with ``energy`` (else 0, inf and 0; the virial is the springs'), the last with ``damping``
    only (else 0: see ``accumulate_bond_forces``). The row buffers gx.. hold one direction at a
    time, so that they stay in L1.
    """
    lo, hi, off, edge, eoff, img = _slot_columns(k, odd, C)
    jrow = base if k == 0 else base + C
    n_flag = _run(
        k=k,
        lo=lo,
        hi=hi,
        i0=base,
        j0=jrow + off,
        shift=0.0,
        n=n,
        x=x,
        y=y,
        th=th,
        vx=vx,
        vy=vy,
        state=state,
        e_break=e_break,
        sd=sd,
        k_n=k_n,
        k_s=k_s,
        wn=wn,
        l0=l0,
        gamma=gamma,
        dt=dt,
        rotation=rotation,
        damping=damping,
        gx=gx,
        gy=gy,
        gt=gt,
        ge=ge,
        gb=gb,
        gq=gq,
        gg=gg,
    )
    if edge >= 0:
        n_flag += _run(
            k=k,
            lo=edge,
            hi=edge + 1,
            i0=base,
            j0=jrow + eoff,
            shift=img * width,
            n=n,
            x=x,
            y=y,
            th=th,
            vx=vx,
            vy=vy,
            state=state,
            e_break=e_break,
            sd=sd,
            k_n=k_n,
            k_s=k_s,
            wn=wn,
            l0=l0,
            gamma=gamma,
            dt=dt,
            rotation=rotation,
            damping=damping,
            gx=gx,
            gy=gy,
            gt=gt,
            ge=ge,
            gb=gb,
            gq=gq,
            gg=gg,
        )
    e_frac = 0.0
    n_new = 0
    if n_flag > 0:
        # scalar pass: the exact path where the series does not hold, then fracture
        for c in range(C):
            if not gb[c]:
                continue
            b = k * n + base + c
            if state[b] != 1:
                continue
            gx[c], gy[c], gt[c], ge[c], ew = _exact(
                b=b,
                n=n,
                bond_j=bond_j,
                bond_image=bond_image,
                x=x,
                y=y,
                th=th,
                width=width,
                k_n=k_n,
                k_s=k_s,
                wn=wn,
                l0=l0,
                rotation=rotation,
            )
            ii, jj, rx, ry = slot_vector(b, n, bond_j, bond_image, x, y, width)
            if damping:
                # the dashpot's force, as the row loop computed it (its g in sd[b])
                gx[c] += sd[b] * rx
                gy[c] += sd[b] * ry
            if fracture and ew >= e_break[b]:
                state[b] = 2
                e_frac += ge[c]
                n_new += 1
                gx[c] = 0.0
                gy[c] = 0.0
                gt[c] = 0.0
                if damping:
                    # no dashpot in this step: its power leaves the books (last step's force
                    # acted before the bond broke and stays)
                    gq[c] -= sd[b] * ((vx[jj] - vx[ii]) * rx + (vy[jj] - vy[ii]) * ry)
                    sd[b] = 0.0
    # near ends (contiguous), then far ends (a contiguous run and one wrapping column)
    for c in range(C):
        u, i = np.uint64(c), np.uint64(base + c)
        fx[i] += gx[u]
        fy[i] += gy[u]
    if rotation:
        for c in range(C):
            tq[np.uint64(base + c)] += gt[np.uint64(c)]
    _scatter(lo, hi, jrow + off, gx, gy, gt, fx, fy, tq, rotation)
    if edge >= 0:
        _scatter(edge, edge + 1, jrow + eoff, gx, gy, gt, fx, fy, tq, rotation)
    # every column of the row has its slot of direction k (lo..hi and the edge)
    d = _sum4(gq, 0, C) if damping else 0.0
    u = 0.0
    m2 = np.inf
    vir = 0.0
    if energy:
        # the forces are scattered: gy is free for scratch (and gx is overwritten)
        u, m2, vir = _strain(
            k=k,
            lo=lo,
            hi=hi,
            i0=base,
            j0=jrow + off,
            shift=0.0,
            n=n,
            x=x,
            y=y,
            state=state,
            sd=sd,
            k_n=k_n,
            l0=l0,
            damping=damping,
            ge=ge,
            gx=gx,
            gl=gy,
        )
        if edge >= 0:
            u2, m22, v2 = _strain(
                k=k,
                lo=edge,
                hi=edge + 1,
                i0=base,
                j0=jrow + eoff,
                shift=img * width,
                n=n,
                x=x,
                y=y,
                state=state,
                sd=sd,
                k_n=k_n,
                l0=l0,
                damping=damping,
                ge=ge,
                gx=gx,
                gl=gy,
            )
            u += u2
            m2 = min(m2, m22)
            vir += v2
    return e_frac, n_new, u, m2, vir, d


@nb.njit(**JIT)
def _strain(k, lo, hi, i0, j0, shift, n, x, y, state, sd, k_n, l0, damping, ge, gx, gl):
    """(strain energy, smallest squared length) of the intact slots of columns lo..hi-1, from
    ge (what the criterion counts: 1/2 k_n max(dn, 0)^2 + 1/2 k_s ds^2) and the compressed
    normal part 1/2 k_n min(dn, 0)^2, which the criterion leaves out, and the slots' virial
    sum r_x F_x (gx: each slot's force on its near end, less the dashpot's g r with
    ``damping``: the springs' virial; the probes' stress). gl is scratch.

    A vectorised loop fills the columns, then sums in four interleaved partial sums (in a fixed
    order: the same bits every time)."""
    sb = k * n + i0
    for c in range(lo, hi):
        u = np.uint64(c)
        i = np.uint64(i0 + c)
        j = np.uint64(j0 + c)
        st = 1.0 if state[np.uint64(sb + c)] == 1 else 0.0
        rx = x[j] - x[i]
        ry = y[j] + shift - y[i]
        l2 = rx * rx + ry * ry
        dc = min(math.sqrt(l2) - l0, 0.0)
        ge[u] = (ge[u] + 0.5 * k_n * dc * dc) * st
        if damping:
            gx[u] = rx * (gx[u] - sd[np.uint64(sb + c)] * rx) * st
        else:
            gx[u] = rx * gx[u] * st
        gl[u] = l2 if st > 0.0 else np.inf
    return _sum4(ge, lo, hi), _min4(gl, lo, hi), _sum4(gx, lo, hi)


@nb.njit(inline="always", **JIT)
def _sum4(a, lo, hi):
    """sum of a[lo:hi] in four interleaved partial sums (a fixed order)."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    c = lo
    while c + 4 <= hi:
        s0 += a[c]
        s1 += a[c + 1]
        s2 += a[c + 2]
        s3 += a[c + 3]
        c += 4
    while c < hi:
        s0 += a[c]
        c += 1
    return (s0 + s1) + (s2 + s3)


@nb.njit(inline="always", **JIT)
def _min4(a, lo, hi):
    m0 = np.inf
    m1 = np.inf
    m2 = np.inf
    m3 = np.inf
    c = lo
    while c + 4 <= hi:
        m0 = min(m0, a[c])
        m1 = min(m1, a[c + 1])
        m2 = min(m2, a[c + 2])
        m3 = min(m3, a[c + 3])
        c += 4
    while c < hi:
        m0 = min(m0, a[c])
        c += 1
    return min(min(m0, m1), min(m2, m3))


@nb.njit(inline="always", **JIT)
def interleave(e, m):
    """The task of iteration e of m: the first half of the iterations takes the even tasks, the
    second the odd ones. A static schedule gives each of two threads a block of iterations, and
    so tasks from the whole depth, not the half by the impact face where most of the fracture
    work is. Tasks of one phase are independent: the results do not depend on the mapping."""
    h = (m + 1) // 2
    return 2 * e if e < h else 2 * (e - h) + 1


@nb.njit(**JIT)
def _aligned(m):
    """A zeroed float64 buffer of m values starting on a 64-byte boundary.

    The row loops read and write these buffers with 32-byte vector moves; the allocator only
    promises 16-byte alignment, and where a buffer landed on an odd 16 bytes every other
    vector access split a cache line: a run ran 11.5 or 16.6 M particle-steps/s by the luck of
    the heap (benchmarks/README.md).
    """
    buf = np.zeros(m + 8)
    off = ((-buf.ctypes.data) % 64) // 8
    return buf[off : off + m]


@nb.njit(**JIT)
def _chunk(
    ch, row_start, n_rows, n_cols, chunk_rows, bond_j, bond_image, state, e_break, sd, x, y, th,
    vx, vy, fx, fy, tq, k_n, k_s, wn, gamma, flyer_end, k_n_f, k_s_f, gamma_f, l0, width, dt,
    rotation, damping, fracture, energy, row_virial,
):  # fmt: skip
    """Bond forces of one chunk of rows; returns (fracture energy, bonds broken, strain energy,
    smallest squared length, dashpot sum), the third and fourth with ``energy`` only, the last
    with ``damping`` only; with ``energy`` each slot's
    r_x F_x goes half to the row of each of its ends in row_virial (rows of the next chunk too:
    the other parity's, so no two threads write one row).

    ``rotation`` and ``damping`` are compile-time constants in each caller below: a run-time
    flag inside the row loops keeps the compiler from vectorising them (likewise fracture is
    tested branch-free, with an infinite e_break where nothing can break).
    """
    n = x.shape[0]
    C = n_cols
    gx = _aligned(C)
    gy = _aligned(C)
    gt = _aligned(C)
    ge = _aligned(C)
    gb = np.zeros(C, np.bool_)
    # the dashpots' row buffers (one value where there are none: nothing reads them)
    gq = _aligned(C if damping else 1)
    gg = _aligned(C if damping else 1)
    e_frac = 0.0
    dsum = 0.0
    n_new = 0
    u = 0.0
    m2 = np.inf
    for r in range(chunk_rows[ch], chunk_rows[ch + 1]):
        odd = ((row_start + r) & 1) == 1
        base = r * C
        # a row of a flyer of another material (particles [0, flyer_end)) has its springs
        kn = k_n_f if base < flyer_end else k_n
        ks = k_s_f if base < flyer_end else k_s
        gm = gamma_f if base < flyer_end else gamma
        # the last row has no slots to a next row (directions 1 and 2)
        for k in range(3 if r + 1 < n_rows else 1):
            e, m, du, dm2, vir, dd = _direction(
                k=k,
                odd=odd,
                base=base,
                C=C,
                n=n,
                bond_j=bond_j,
                bond_image=bond_image,
                x=x,
                y=y,
                th=th,
                vx=vx,
                vy=vy,
                fx=fx,
                fy=fy,
                tq=tq,
                state=state,
                e_break=e_break,
                sd=sd,
                k_n=kn,
                k_s=ks,
                wn=wn,
                l0=l0,
                gamma=gm,
                dt=dt,
                width=width,
                rotation=rotation,
                damping=damping,
                fracture=fracture,
                energy=energy,
                gx=gx,
                gy=gy,
                gt=gt,
                ge=ge,
                gb=gb,
                gq=gq,
                gg=gg,
            )
            e_frac += e
            dsum += dd
            n_new += m
            u += du
            m2 = min(m2, dm2)
            if energy:
                row_virial[r] += 0.5 * vir
                row_virial[r + 1 if k > 0 else r] += 0.5 * vir
    return e_frac, n_new, u, m2, dsum


def _bond_pass(rotation, damping):
    """The parallel bond pass with ``rotation`` and ``damping`` fixed at compile time: a
    run-time flag inside the row loops keeps the compiler from vectorising them, so each
    setting gets its own compiled function (numba freezes a closure's variables as constants,
    and its on-disk cache keys each by their values). Chunks of one parity share no row and
    run in parallel. With ``damping`` the bond dashpots act in the same row loops (MODEL.md
    section 3), each chunk's sum of their dissipation to book goes to chunk_damping, and each
    slot's g to sd (see ``accumulate_bond_forces``)."""

    @nb.njit(parallel=True, **JIT)
    def bond_pass(
        row_start, n_rows, n_cols, chunk_rows, bond_j, bond_image, state, e_break, sd, x, y, th,
        vx, vy, fx, fy, tq, k_n, k_s, wn, gamma, flyer_end, k_n_f, k_s_f, gamma_f, l0, width,
        dt, fracture, energy, chunk_fracture, chunk_breaks, chunk_sums, chunk_damping,
        row_virial,
    ):  # fmt: skip
        n_chunks = chunk_rows.shape[0] - 1
        for parity in range(2):
            m_p = (n_chunks - parity + 1) // 2
            for e_q in nb.prange(m_p):
                ch = 2 * interleave(e_q, m_p) + parity
                e, m, u, m2, d = _chunk(
                    ch=ch,
                    row_start=row_start,
                    n_rows=n_rows,
                    n_cols=n_cols,
                    chunk_rows=chunk_rows,
                    bond_j=bond_j,
                    bond_image=bond_image,
                    state=state,
                    e_break=e_break,
                    sd=sd,
                    x=x,
                    y=y,
                    th=th,
                    vx=vx,
                    vy=vy,
                    fx=fx,
                    fy=fy,
                    tq=tq,
                    k_n=k_n,
                    k_s=k_s,
                    wn=wn,
                    gamma=gamma,
                    flyer_end=flyer_end,
                    k_n_f=k_n_f,
                    k_s_f=k_s_f,
                    gamma_f=gamma_f,
                    l0=l0,
                    width=width,
                    dt=dt,
                    rotation=rotation,
                    damping=damping,
                    fracture=fracture,
                    energy=energy,
                    row_virial=row_virial,
                )
                chunk_fracture[ch] += e
                chunk_breaks[ch] += m
                if damping:
                    chunk_damping[ch] = d
                if energy:
                    chunk_sums[ch, 0] = u
                    chunk_sums[ch, 1] = m2

    return bond_pass


_bond_pass_rotating = _bond_pass(True, False)
_bond_pass_fixed = _bond_pass(False, False)
_bond_pass_rotating_damped = _bond_pass(True, True)
_bond_pass_fixed_damped = _bond_pass(False, True)
#: (rotation, damping) -> the bond pass compiled for it
BOND_PASSES = {
    (True, False): _bond_pass_rotating,
    (False, False): _bond_pass_fixed,
    (True, True): _bond_pass_rotating_damped,
    (False, True): _bond_pass_fixed_damped,
}

_OVERLOAD_JIT = {k: v for k, v in JIT.items() if k != "cache"}
_DAMPING_MISMATCH = "damping must be consts.gamma > 0 (the bond pass with or without dashpots)"


def bond_pass_for(rotation, damping, gamma, args):
    """The bond pass of (rotation, damping) on ``args``; ``damping`` None: consts.gamma > 0
    (``gamma``) decides, as it always does in effect (a given ``damping`` must agree with it).

    Compiled, this is an overload that chooses at compile time where the flags are literals
    (``kernels.jit.call_literal``): a kernel compiled for one (rotation, damping) then links
    and compiles one of the four passes, not all four. The compile of the passes and of every
    kernel that links them is most of a cold start (benchmarks/README.md), and a study's cases
    mostly use one (rotating and damped: fracture and the default damping_ratio). Where the
    flags are run-time values the four are compiled and chosen at run time. Without the jit
    (NUMBA_DISABLE_JIT) this Python body runs."""
    d = gamma > 0.0
    if damping is not None and bool(damping) != d:
        raise ValueError(_DAMPING_MISMATCH)
    BOND_PASSES[bool(rotation), d](*args)


@overload(bond_pass_for, prefer_literal=True, jit_options=_OVERLOAD_JIT)
def _bond_pass_for(rotation, damping, gamma, args):
    none = (types.NoneType, types.Omitted)
    if isinstance(rotation, types.BooleanLiteral) and isinstance(damping, types.BooleanLiteral):
        fn = BOND_PASSES[rotation.literal_value, damping.literal_value]
        d = damping.literal_value

        def fixed(rotation, damping, gamma, args):
            if (gamma > 0.0) != d:
                raise ValueError(_DAMPING_MISMATCH)
            fn(*args)

        return fixed
    if isinstance(damping, none) or damping is None:  # None: gamma decides

        def by_gamma(rotation, damping, gamma, args):
            _chosen(rotation, gamma > 0.0, args)

        return by_gamma

    def checked(rotation, damping, gamma, args):
        if damping != (gamma > 0.0):
            raise ValueError(_DAMPING_MISMATCH)
        _chosen(rotation, damping, args)

    return checked


@nb.njit(**JIT)
def _chosen(rotation, damping, args):
    if damping:
        if rotation:
            _bond_pass_rotating_damped(*args)
        else:
            _bond_pass_fixed_damped(*args)
    elif rotation:
        _bond_pass_rotating(*args)
    else:
        _bond_pass_fixed(*args)


# inlined into its callers (numba's IR): a kernel of its own would be one more module that
# links and compiles the bond pass again (benchmarks/README.md, the cold start)
@nb.njit(inline="always", **JIT)
def accumulate_bond_forces(
    slots, particles, consts, books, rotation, fracture, energy, damping=None
):
    """Add the forces and torques of every intact bond to particles.fx, .fy, .tau.

    Bundles: ``slots`` Slots, ``particles`` Particles, ``consts`` Constants, ``books`` Books (see
    ``kernels.state``). With ``fracture``, a bond whose w E_n + E_s (E_n = 1/2 k_n max(dn,0)^2,
    E_s = 1/2 k_s ds^2, w = consts.tension_weight = E_s* / E_n*) reaches e_break[b] (E_s*)
    breaks in this call (state 2) and exerts no force; its energy E_n + E_s is added
    to books.chunk_fracture[c] and the count to books.chunk_breaks[c]. With ``energy``, each
    chunk's strain energy and smallest squared length of the bonds intact after the pass go to
    books.chunk_sums[c] and each row's half of its slots' r_x F_x to books.row_virial (what an
    output sample reads; the springs' forces only).

    Velocities enter only through the dashpot (consts.gamma > 0), which acts in the same pass
    (MODEL.md section 3) on the half-step velocities v' the pass sees: on i, g r with
    g = gamma (dv' . r) / |r|^2 (dv' = v'_j - v'_i), kept per slot in books.slot_damping. Velocity
    Verlet makes that force do the work h F . (v'_{n} + v'_{n+1}) in all (h = dt/2, v'_{n+1}
    the next pass's half-step velocities; v_n is their mean), so the dissipation of slot b is
    h g (r . dv'_n + r . dv'_{n+1}): this pass books each slot's first part and the second
    part of the force of the pass before, last pass's g at last pass's r = r - dt dv' (the
    drift in between), in books.chunk_damping[c] (times h, the caller's; the chunks' sums are
    added in chunk order, the same bits on any number of threads). A bond that breaks in the
    pass has no dashpot force in it. The loop books that (``integrate.advance``); a pass that
    only evaluates forces (``recompute_forces``, a sample's measurement into scratch books)
    leaves it.
    """
    if consts.gamma > 0.0 and books.slot_damping.shape[0] != slots.state.shape[0]:
        raise ValueError("a damped bond pass needs Books.slot_damping of one value per slot")
    args = (
        slots.row_start,
        slots.n_rows,
        slots.n_cols,
        slots.chunk_rows,
        slots.bond_j,
        slots.bond_image,
        slots.state,
        slots.e_break,
        books.slot_damping,
        particles.x,
        particles.y,
        particles.theta,
        particles.vx,
        particles.vy,
        particles.fx,
        particles.fy,
        particles.tau,
        consts.k_n,
        consts.k_s,
        consts.tension_weight,
        consts.gamma,
        consts.flyer_end,
        consts.flyer_k_n,
        consts.flyer_k_s,
        consts.flyer_gamma,
        consts.l0,
        consts.y_period,
        consts.dt,
        fracture,
        energy,
        books.chunk_fracture,
        books.chunk_breaks,
        books.chunk_sums,
        books.chunk_damping,
        books.row_virial,
    )
    if energy:
        books.row_virial[:] = 0.0
    bond_pass_for(rotation, damping, consts.gamma, args)


@nb.njit(inline="always", **JIT)
def slot_springs(i, consts):
    """(k_n, k_s) of a slot whose near end is particle i (Constants k): a flyer of another
    material's (particles [0, consts.flyer_end)) or the target's. A bond never joins the two."""
    if i < consts.flyer_end:
        return consts.flyer_k_n, consts.flyer_k_s
    return consts.k_n, consts.k_s


@nb.njit(inline="always", **JIT)
def _exact(b, n, bond_j, bond_image, x, y, th, width, k_n, k_s, wn, l0, rotation):
    """(gx, gy, torque, strain energy, criterion energy wn E_n + E_s) of slot b by the exact
    (atan2) path."""
    rx, ry, l, dn, ds = slot_geometry(b, n, bond_j, bond_image, x, y, th, width, l0, rotation)
    fn = k_n * dn
    ft = k_s * ds * l0 / l
    dnt = max(dn, 0.0)
    e = 0.5 * k_n * dnt * dnt + 0.5 * k_s * ds * ds
    ew = e + (wn - 1.0) * (0.5 * dnt * dnt * k_n)  # as in _pair
    return (fn * rx - ft * ry) / l, (fn * ry + ft * rx) / l, 0.5 * l0 * k_s * ds, e, ew


@nb.njit(**JIT)
def bond_energy(slots, particles, consts, rotation):
    """Strain energy stored in the intact bonds (Slots, Particles, Constants)."""
    bond_j, bond_image, state = slots.bond_j, slots.bond_image, slots.state
    x, y, th = particles.x, particles.y, particles.theta
    l0, width = consts.l0, consts.y_period
    n = x.shape[0]
    u = 0.0
    for b in range(bond_j.shape[0]):
        if state[b] != 1:
            continue
        _, _, _, dn, ds = slot_geometry(b, n, bond_j, bond_image, x, y, th, width, l0, rotation)
        k_n, k_s = slot_springs(b % n, consts)
        u += 0.5 * k_n * dn * dn + 0.5 * k_s * ds * ds
    return u


@nb.njit(**JIT)
def bond_virial_xx(listed, weight, slots, particles, consts, rotation):
    """Sum over the ``listed`` slots of weight * r_x * F_i,x (the xx virial of those bonds)."""
    bond_j, bond_image, state = slots.bond_j, slots.bond_image, slots.state
    x, y, th = particles.x, particles.y, particles.theta
    l0, width = consts.l0, consts.y_period
    n = x.shape[0]
    total = 0.0
    for q in range(listed.shape[0]):
        b = listed[q]
        if state[b] != 1:
            continue
        rx, ry, l, dn, ds = slot_geometry(b, n, bond_j, bond_image, x, y, th, width, l0, rotation)
        k_n, k_s = slot_springs(b % n, consts)
        gx = (k_n * dn * rx - k_s * ds * l0 / l * ry) / l
        total += weight[q] * rx * gx
    return total
