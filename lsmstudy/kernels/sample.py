"""One output sample in compiled passes: energies, damage, the free surface, the probes and the
validity guard's numbers (MODEL.md section 8), for ``recorder.Recorder``.

The bonds' strain energy is summed along lattice rows like the force kernel (``bonds``): a
row's slots of one direction in a loop the compiler vectorises (the asin series), then a scalar
pass for the few slots outside the series, with the exact path. Sums are made chunk by chunk of
rows (the force kernel's chunks) and added in chunk order, and the contacts' per strip in strip
order, so a sample is the same to the bit on any number of threads.

``take(...)`` fills ``out`` (float64, ``SAMPLE_SIZE + 2 * n_probes``) with, at the indices below:
kinetic energy (translation and rotation), the bonds' strain energy, the broken target bonds,
the smallest centre distance over intact bonds and contact pairs, 1 if every position and
velocity is finite (else 0), the free-surface velocity, then per probe its mean v_x and its
virial sum sum 1/2 r_x F_x over its bonds and contacts (the caller divides by its area).
"""

import math

import numba as nb
import numpy as np

from .bonds import (
    SERIES_LIMIT,
    SLOT_COS,
    SLOT_SIN,
    _slot_columns,
    asin_series,
    slot_geometry,
    slot_springs,
    wrap_angle,
)
from .contacts import flyer_pairs, min_image, pair_springs
from .jit import JIT
from .state import MEASURED, N_MAIN, N_PAIRS, N_STEPS, N_STRIPS

S_KINETIC = 0
S_STRAIN = 1
S_BROKEN = 2
S_MIN_SEPARATION = 3
S_FINITE = 4
S_FREE_SURFACE = 5
SAMPLE_SIZE = 6


@nb.njit(inline="always", **JIT)
def _pair_energy(rx, ry, thsum, c0, s0, st, k_n, k_s, l0, rotation):
    """(strain energy, squared length or inf, needs the exact path) of one slot, series path;
    st is 1 for an intact bond and 0 otherwise (see ``bonds._pair``)."""
    l2 = rx * rx + ry * ry + 1e-300
    l = math.sqrt(l2)
    s = (c0 * ry - s0 * rx) / l
    a = 2.0 * asin_series(s)
    if rotation:
        a = wrap_angle(a - thsum)
    ds = 0.5 * l0 * a
    dn = l - l0
    u = (0.5 * k_n * dn * dn + 0.5 * k_s * ds * ds) * st
    bad = ((c0 * rx + s0 * ry <= 0.0) | (abs(s) > SERIES_LIMIT)) & (st > 0.0)
    return u, l2 if st > 0.0 else np.inf, bad


@nb.njit(**JIT)
def _energy_run(k, lo, hi, i0, j0, shift, n, x, y, th, state, k_n, k_s, l0, rotation, gu, gl,
                gb):  # fmt: skip
    c0 = SLOT_COS[k]
    s0 = SLOT_SIN[k]
    sb = k * n + i0
    n_flag = 0
    for c in range(lo, hi):
        u = np.uint64(c)
        i = np.uint64(i0 + c)
        j = np.uint64(j0 + c)
        b = np.uint64(sb + c)
        st = 1.0 if state[b] == 1 else 0.0
        thsum = th[i] + th[j] if rotation else 0.0
        e, l2, bad = _pair_energy(
            x[j] - x[i], y[j] + shift - y[i], thsum, c0, s0, st, k_n, k_s, l0, rotation
        )
        gu[u] = e
        gl[u] = l2
        gb[u] = bad
        n_flag += bad
    return n_flag


@nb.njit(**JIT)
def _energy_chunk(ch, s, x, y, th, k_t, k_st, flyer_end, k_nf, k_sf, l0, width, rotation):
    """(strain energy, smallest squared bond length) of the intact bonds of one chunk of rows
    (the springs of a flyer of another material on its rows: particles below flyer_end)."""
    row_start, n_rows, C, chunk_rows = s.row_start, s.n_rows, s.n_cols, s.chunk_rows
    bond_j, bond_image, state = s.bond_j, s.bond_image, s.state
    n = x.shape[0]
    gu = np.empty(C)
    gl = np.empty(C)
    gb = np.zeros(C, np.bool_)
    total = 0.0
    m2 = np.inf
    for r in range(chunk_rows[ch], chunk_rows[ch + 1]):
        odd = ((row_start + r) & 1) == 1
        base = r * C
        k_n = k_nf if base < flyer_end else k_t
        k_s = k_sf if base < flyer_end else k_st
        for k in range(3 if r + 1 < n_rows else 1):
            lo, hi, off, edge, eoff, img = _slot_columns(k, odd, C)
            jrow = base if k == 0 else base + C
            n_flag = _energy_run(
                k, lo, hi, base, jrow + off, 0.0, n, x, y, th, state, k_n, k_s, l0, rotation,
                gu, gl, gb,
            )  # fmt: skip
            if edge >= 0:
                n_flag += _energy_run(
                    k, edge, edge + 1, base, jrow + eoff, img * width, n, x, y, th, state, k_n,
                    k_s, l0, rotation, gu, gl, gb,
                )  # fmt: skip
            if n_flag > 0:
                for c in range(C):
                    if gb[c]:
                        _, _, _, dn, ds = slot_geometry(
                            k * n + base + c, n, bond_j, bond_image, x, y, th, width, l0, rotation
                        )
                        gu[c] = 0.5 * k_n * dn * dn + 0.5 * k_s * ds * ds
            for c in range(C):
                total += gu[c]
                m2 = min(m2, gl[c])
    return total, m2


@nb.njit(**JIT)
def _kinetic_chunk(lo, hi, vx, vy, om, mass, inertia, rotation):
    """Kinetic energy of particles lo..hi-1, in four interleaved partial sums (a fixed order)."""
    e0 = e1 = e2 = e3 = 0.0
    i = lo
    while i + 4 <= hi:
        e0 += vx[i] * vx[i] + vy[i] * vy[i]
        e1 += vx[i + 1] * vx[i + 1] + vy[i + 1] * vy[i + 1]
        e2 += vx[i + 2] * vx[i + 2] + vy[i + 2] * vy[i + 2]
        e3 += vx[i + 3] * vx[i + 3] + vy[i + 3] * vy[i + 3]
        i += 4
    while i < hi:
        e0 += vx[i] * vx[i] + vy[i] * vy[i]
        i += 1
    e = 0.5 * mass * ((e0 + e1) + (e2 + e3))
    if rotation:
        r0 = r1 = r2 = r3 = 0.0
        i = lo
        while i + 4 <= hi:
            r0 += om[i] * om[i]
            r1 += om[i + 1] * om[i + 1]
            r2 += om[i + 2] * om[i + 2]
            r3 += om[i + 3] * om[i + 3]
            i += 4
        while i < hi:
            r0 += om[i] * om[i]
            i += 1
        e += 0.5 * inertia * ((r0 + r1) + (r2 + r3))
    return e


@nb.njit(parallel=True, **JIT)
def _chunks(par, s, k, target, parts, rotation, measured):
    for ch in nb.prange(s.chunk_rows.shape[0] - 1):
        if rotation:
            _one_chunk(ch, par, s, k, target, parts, True, measured)
        else:
            _one_chunk(ch, par, s, k, target, parts, False, measured)


@nb.njit(**JIT)
def _one_chunk(ch, par, s, k, target, parts, rotation, measured):
    """parts[ch] = (kinetic, broken target bonds, all finite[, strain, min squared bond length
    where not ``measured`` by the last force pass])."""
    lo, hi = s.chunk_rows[ch] * s.n_cols, s.chunk_rows[ch + 1] * s.n_cols
    x, y, th, vx, vy = par.x, par.y, par.theta, par.vx, par.vy
    if not measured:
        parts[ch, 3], parts[ch, 4] = _energy_chunk(
            ch, s, x, y, th, k.k_n, k.k_s, k.flyer_end, k.flyer_k_n, k.flyer_k_s, k.l0, k.width,
            rotation,
        )  # fmt: skip
    # a flyer of another material: its particles [0, flyer_end) with its mass
    fe = min(max(k.flyer_end, lo), hi)
    parts[ch, 0] = _kinetic_chunk(fe, hi, vx, vy, par.omega, k.mass, k.inertia, rotation)
    if fe > lo:
        parts[ch, 0] += _kinetic_chunk(
            lo, fe, vx, vy, par.omega, k.flyer_mass, k.flyer_inertia, rotation
        )
    n = x.shape[0]
    state = s.state
    broken = 0
    bad = 0
    for i in range(lo, hi):
        # x - x is 0 where x is finite and NaN where it is not (and NaN != 0)
        d = (x[i] - x[i]) + (y[i] - y[i]) + (vx[i] - vx[i]) + (vy[i] - vy[i])
        bad += np.int64(d != 0.0)
    for q in range(3):
        for i in range(q * n + lo, q * n + hi):
            broken += np.int64(target[i]) * np.int64(state[i] != 1)
    parts[ch, 1] = broken
    parts[ch, 2] = 1.0 if bad == 0 else 0.0


@nb.njit(**JIT)
def chunk_sums(par, s, con, k, books, target, rotation):
    """(kinetic, strain, broken target bonds, min squared bond length, all finite) over the
    lattice, summed in chunk order; the strain and bond length from the last force pass where
    it measured them (counts[MEASURED] is this step), else computed here."""
    n_chunks = s.chunk_rows.shape[0] - 1
    measured = con.counts[MEASURED] == con.counts[N_STEPS]
    parts = np.zeros((n_chunks, 5))
    _chunks(par, s, k, target, parts, rotation, measured)
    if measured:
        for ch in range(n_chunks):
            parts[ch, 3] = books.chunk_sums[ch, 0]
            parts[ch, 4] = books.chunk_sums[ch, 1]
    out = np.zeros(5)
    out[3] = np.inf
    out[4] = 1.0
    for ch in range(n_chunks):
        out[0] += parts[ch, 0]
        out[1] += parts[ch, 3]
        out[2] += parts[ch, 1]
        out[3] = min(out[3], parts[ch, 4])
        out[4] = min(out[4], parts[ch, 2])
    return out


@nb.njit(inline="always", **JIT)
def _pair_virial(q, con, x, y, k_t, d, width, slab, vir, row, fl):
    """Adds pair q's 1/2 r_x F_x to vir[row, probe] of each end in a probe slab (k_t: the
    target's contact stiffness; fl: ``contacts.flyer_pairs``)."""
    i = con.pair_i[q]
    j = con.pair_j[q]
    if slab[i] < 0 and slab[j] < 0:
        return
    k_n, _ = pair_springs(i, j, k_t, 0.0, fl)
    rx = x[j] - x[i]
    ry = min_image(y[j] - y[i], width)
    l2 = rx * rx + ry * ry
    if l2 < d * d:
        l = math.sqrt(l2)
        g = rx * (k_n * (l - d) * rx / l - con.pair_ft[q] * ry / l)
        if slab[i] >= 0:
            vir[row, slab[i]] += 0.5 * g
        if slab[j] >= 0:
            vir[row, slab[j]] += 0.5 * g


@nb.njit(parallel=True, **JIT)
def _pair_strips(con, x, y, k_n, d, width, slab, vir, fl):
    start = con.strip_start
    for s in nb.prange(con.counts[N_STRIPS]):
        for q in range(start[s], start[s + 1]):
            _pair_virial(q, con, x, y, k_n, d, width, slab, vir, s, fl)


@nb.njit(**JIT)
def pair_sums(con, par, k, slab, n_probes):
    """(per-probe contact virial sums [n_probes], smallest squared pair distance): the sums
    strip by strip in parallel, added in strip order, then the pairs added since the rebuild;
    the distance from the last contact pass (con.strip_min)."""
    n_strips = con.counts[N_STRIPS]
    x, y = par.x, par.y
    out = np.zeros(n_probes)
    if n_probes > 0:
        vir = np.zeros((n_strips + 1, n_probes))
        fl = flyer_pairs(k)
        _pair_strips(con, x, y, k.k_n, k.l0, k.width, slab, vir, fl)
        for q in range(con.counts[N_MAIN], con.counts[N_PAIRS]):
            _pair_virial(q, con, x, y, k.k_n, k.l0, k.width, slab, vir, n_strips, fl)
        for s in range(n_strips + 1):
            for p in range(n_probes):
                out[p] += vir[s, p]
    return out, con.strip_min[: n_strips + 1].min()


@nb.njit(**JIT)
def take(par, s, con, k, books, rotation, contacts, target, rear_idx, members, member_start,
         slots, weights, slot_start, rows, row_start, slab, out):  # fmt: skip
    """One sample into ``out`` (see the module docstring). ``members``/``member_start`` and
    ``slots``/``weights``/``slot_start`` list each probe's particles and its slots with their
    weights (CSR); ``slab`` [n] is each particle's probe (-1: none). Where each probe's
    particles are whole lattice rows (``rows``/``row_start``, CSR; empty: they are not) and the
    last force pass measured them, the bonds' virial is read from books.row_virial."""
    sums = chunk_sums(par, s, con, k, books, target, rotation)
    out[S_KINETIC] = sums[0]
    out[S_STRAIN] = sums[1]
    out[S_BROKEN] = sums[2]
    out[S_FINITE] = sums[4]
    m2 = sums[3]
    n_probes = member_start.shape[0] - 1
    if contacts and con.counts[N_PAIRS] > 0:
        vir, pm2 = pair_sums(con, par, k, slab, n_probes)
        m2 = min(m2, pm2)
    else:
        vir = np.zeros(n_probes)
    out[S_MIN_SEPARATION] = math.sqrt(m2)
    vx = par.vx
    v = 0.0
    for q in range(rear_idx.shape[0]):
        v += vx[rear_idx[q]]
    out[S_FREE_SURFACE] = v / rear_idx.shape[0]
    x, y, th = par.x, par.y, par.theta
    n = x.shape[0]
    by_rows = row_start[-1] > 0 and con.counts[MEASURED] == con.counts[N_STEPS]
    for p in range(n_probes):
        v = 0.0
        for q in range(member_start[p], member_start[p + 1]):
            v += vx[members[q]]
        out[SAMPLE_SIZE + p] = v / max(member_start[p + 1] - member_start[p], 1)
        w = 0.0
        if by_rows:
            for q in range(row_start[p], row_start[p + 1]):
                w += books.row_virial[rows[q]]
            out[SAMPLE_SIZE + n_probes + p] = w + vir[p]
            continue
        for q in range(slot_start[p], slot_start[p + 1]):
            b = slots[q]
            if s.state[b] != 1:
                continue
            rx, ry, l, dn, ds = slot_geometry(
                b, n, s.bond_j, s.bond_image, x, y, th, k.width, k.l0, rotation
            )
            k_n, k_s = slot_springs(b % n, k)
            w += weights[q] * rx * (k_n * dn * rx - k_s * ds * k.l0 / l * ry) / l
        out[SAMPLE_SIZE + n_probes + p] = w + vir[p]
