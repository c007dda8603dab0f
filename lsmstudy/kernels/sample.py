"""One output sample in compiled passes: energies, damage, the free surface, the probes and the
validity guard's numbers (MODEL.md section 8), for ``recorder.Recorder``.

The bonds' strain energy and shortest bond are what the force pass measures (``bonds``, with
``energy``): the step before a sample asks it to; where it did not, the sample runs that pass
itself on scratch forces and books (the state is left as it was). Sums are made chunk by chunk
of rows (the force kernel's chunks) and added in chunk order, and the contacts' per strip in
strip order, so a sample is the same to the bit on any number of threads.

``take(...)`` fills ``out`` (float64, ``SAMPLE_SIZE + 2 * n_probes``) with, at the indices below:
kinetic energy (translation and rotation), the bonds' strain energy, the broken target bonds,
the smallest centre distance over intact bonds and contact pairs, 1 if every position and
velocity is finite (else 0), the free-surface velocity, then per probe its mean v_x and its
virial sum sum 1/2 r_x F_x over its bonds and contacts (the caller divides by its area).
"""

import math

import numba as nb
import numpy as np

from lsmstudy.kernels.bonds import accumulate_bond_forces, slot_geometry, slot_springs
from lsmstudy.kernels.contacts import flyer_pairs, min_image, pair_springs
from lsmstudy.kernels.jit import JIT
from lsmstudy.kernels.state import MEASURED, N_MAIN, N_PAIRS, N_STEPS, N_STRIPS, Books, Particles

S_KINETIC = 0
S_STRAIN = 1
S_BROKEN = 2
S_MIN_SEPARATION = 3
S_FINITE = 4
S_FREE_SURFACE = 5
SAMPLE_SIZE = 6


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


# serial: a sample's sums over the particles cost a few bond passes' worth of a step at most,
# once an output interval, and a prange here was 8 s of a cold compile (its gufunc, and the
# chunk's kernel compiled twice more for it: benchmarks/README.md, the compile profile)
@nb.njit(**JIT)
def _chunks(particles, slots, consts, target, parts, rotation):
    for ch in range(slots.chunk_rows.shape[0] - 1):
        if rotation:  # a constant flag: the kinetic sums' vector code (and their bits)
            _one_chunk(ch, particles, slots, consts, target, parts, True)
        else:
            _one_chunk(ch, particles, slots, consts, target, parts, False)


# inlined into _chunks (numba's IR), once per value of rotation: a kernel of its own was
# compiled, and linked and made machine code of, once for each (--profile)
@nb.njit(inline="always", **JIT)
def _one_chunk(ch, particles, slots, consts, target, parts, rotation):
    """parts[ch] = (kinetic, broken target bonds, all finite)."""
    lo, hi = slots.chunk_rows[ch] * slots.n_cols, slots.chunk_rows[ch + 1] * slots.n_cols
    x, y, vx, vy = particles.x, particles.y, particles.vx, particles.vy
    # a flyer of another material: its particles [0, flyer_end) with its mass
    fe = min(max(consts.flyer_end, lo), hi)
    parts[ch, 0] = _kinetic_chunk(
        fe, hi, vx, vy, particles.omega, consts.mass, consts.inertia, rotation
    )
    if fe > lo:
        parts[ch, 0] += _kinetic_chunk(
            lo, fe, vx, vy, particles.omega, consts.flyer_mass, consts.flyer_inertia, rotation
        )
    n = x.shape[0]
    state = slots.state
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


@nb.njit(inline="always", **JIT)  # see bonds.accumulate_bond_forces
def _measure(particles, slots, consts, books, rotation, damping=None):
    """Per chunk (strain energy, smallest squared bond length) of the present state: the force
    pass with ``energy``, into scratch forces and books, so that nothing of the state or of
    ``books`` changes (no fracture: a sample breaks nothing)."""
    n = particles.x.shape[0]
    scratch = Particles(
        particles.x,
        particles.y,
        particles.theta,
        particles.vx,
        particles.vy,
        particles.omega,
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        particles.inv_mass,
    )
    sums = np.zeros_like(books.chunk_sums)
    measured = Books(
        books.acc.copy(),
        np.zeros_like(books.chunk_fracture),
        np.zeros_like(books.chunk_breaks),
        sums,
        np.zeros_like(books.row_virial),
        books.slot_damping.copy(),  # the dashpots' g: the pass writes it
        np.zeros_like(books.chunk_damping),
    )
    # bool(): a literal fracture or energy flag would compile a second copy of the bond pass
    # (numba specialises a call on Literal[bool]); advance passes run-time ones, of type bool
    no, yes = bool(False), bool(True)  # noqa: UP018
    accumulate_bond_forces(slots, scratch, consts, measured, rotation, no, yes, damping)
    return sums


@nb.njit(inline="always", **JIT)  # see bonds.accumulate_bond_forces
def chunk_sums(particles, slots, pairs, consts, books, target, rotation, damping=None):
    """(kinetic, strain, broken target bonds, min squared bond length, all finite) over the
    lattice, summed in chunk order; the strain and bond length from the last force pass where
    it measured them (counts[MEASURED] is this step), else from such a pass run here."""
    n_chunks = slots.chunk_rows.shape[0] - 1
    parts = np.zeros((n_chunks, 5))
    _chunks(particles, slots, consts, target, parts, bool(rotation))  # one _chunks for both
    sums = books.chunk_sums
    if pairs.counts[MEASURED] != pairs.counts[N_STEPS]:
        sums = _measure(particles, slots, consts, books, rotation, damping)
    for ch in range(n_chunks):
        parts[ch, 3] = sums[ch, 0]
        parts[ch, 4] = sums[ch, 1]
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
def _pair_virial(q, pairs, x, y, k_t, d, width, slab, vir, row, fl):
    """Adds pair q's 1/2 r_x F_x to vir[row, probe] of each end in a probe slab (k_t: the
    target's contact stiffness; fl: ``contacts.flyer_pairs``)."""
    i = pairs.pair_i[q]
    j = pairs.pair_j[q]
    if slab[i] < 0 and slab[j] < 0:
        return
    k_n, _ = pair_springs(i, j, k_t, 0.0, fl)
    rx = x[j] - x[i]
    ry = min_image(y[j] - y[i], width)
    l2 = rx * rx + ry * ry
    if l2 < d * d:
        l = math.sqrt(l2)
        g = rx * (k_n * (l - d) * rx / l - pairs.pair_ft[q] * ry / l)
        if slab[i] >= 0:
            vir[row, slab[i]] += 0.5 * g
        if slab[j] >= 0:
            vir[row, slab[j]] += 0.5 * g


@nb.njit(parallel=True, **JIT)
def _pair_strips(pairs, x, y, k_n, d, width, slab, vir, fl):
    start = pairs.strip_start
    for s in nb.prange(pairs.counts[N_STRIPS]):
        for q in range(start[s], start[s + 1]):
            _pair_virial(
                q=q,
                pairs=pairs,
                x=x,
                y=y,
                k_t=k_n,
                d=d,
                width=width,
                slab=slab,
                vir=vir,
                row=s,
                fl=fl,
            )


@nb.njit(**JIT)
def pair_sums(pairs, particles, consts, slab, n_probes):
    """(per-probe contact virial sums [n_probes], smallest squared pair distance): the sums
    strip by strip in parallel, added in strip order, then the pairs added since the rebuild;
    the distance from the last contact pass (pairs.strip_min)."""
    n_strips = pairs.counts[N_STRIPS]
    x, y = particles.x, particles.y
    out = np.zeros(n_probes)
    if n_probes > 0:
        vir = np.zeros((n_strips + 1, n_probes))
        fl = flyer_pairs(consts)
        _pair_strips(pairs, x, y, consts.k_n, consts.l0, consts.y_period, slab, vir, fl)
        for q in range(pairs.counts[N_MAIN], pairs.counts[N_PAIRS]):
            _pair_virial(
                q=q,
                pairs=pairs,
                x=x,
                y=y,
                k_t=consts.k_n,
                d=consts.l0,
                width=consts.y_period,
                slab=slab,
                vir=vir,
                row=n_strips,
                fl=fl,
            )
        for s in range(n_strips + 1):
            for p in range(n_probes):
                out[p] += vir[s, p]
    return out, pairs.strip_min[: n_strips + 1].min()


@nb.njit(**JIT)
def take(
    particles, slots, pairs, consts, books, rotation, contacts, target, rear_idx, probes, out,
    damping=None,
):  # fmt: skip
    """One sample into ``out`` (see the module docstring); ``probes`` the Probes bundle
    (``kernels.state``). Where each probe's particles are whole lattice rows and the last force
    pass measured them, the bonds' virial is read from books.row_virial."""
    members, member_start, slab = probes.members, probes.member_start, probes.slab
    probe_slots, weights, slot_start = probes.slots, probes.weights, probes.slot_start
    rows, row_start = probes.rows, probes.row_start
    sums = chunk_sums(particles, slots, pairs, consts, books, target, rotation, damping)
    out[S_KINETIC] = sums[0]
    out[S_STRAIN] = sums[1]
    out[S_BROKEN] = sums[2]
    out[S_FINITE] = sums[4]
    m2 = sums[3]
    n_probes = member_start.shape[0] - 1
    if contacts and pairs.counts[N_PAIRS] > 0:
        vir, pm2 = pair_sums(pairs, particles, consts, slab, n_probes)
        m2 = min(m2, pm2)
    else:
        vir = np.zeros(n_probes)
    out[S_MIN_SEPARATION] = math.sqrt(m2)
    vx = particles.vx
    v = 0.0
    for q in range(rear_idx.shape[0]):
        v += vx[rear_idx[q]]
    out[S_FREE_SURFACE] = v / rear_idx.shape[0]
    x, y, th = particles.x, particles.y, particles.theta
    n = x.shape[0]
    by_rows = row_start[-1] > 0 and pairs.counts[MEASURED] == pairs.counts[N_STEPS]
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
            b = probe_slots[q]
            if slots.state[b] != 1:
                continue
            rx, ry, l, dn, ds = slot_geometry(
                b, n, slots.bond_j, slots.bond_image, x, y, th, consts.y_period, consts.l0, rotation
            )
            k_n, k_s = slot_springs(b % n, consts)
            w += weights[q] * rx * (k_n * dn * rx - k_s * ds * consts.l0 / l * ry) / l
        out[SAMPLE_SIZE + n_probes + p] = w + vir[p]
