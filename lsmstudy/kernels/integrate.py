"""Velocity Verlet for translation and rotation, and the step loop (MODEL.md section 7).

    v_{n+1/2} = v_n + (dt/2) F_n / m,   x_{n+1} = x_n + dt v_{n+1/2}
    F_{n+1} = F(x_{n+1}, v_{n+1/2}),     v_{n+1} = v_{n+1/2} + (dt/2) F_{n+1} / m
and the same for (theta, omega, tau, I). A particle with inv_mass 0 (a piston row, an absent
site) keeps its velocity. ``Books.acc`` books the energy that leaves or enters the particles,
in the order of the ledger (``kernels.state.LEDGER``), then its registers.

The contact pairs live in fixed-capacity buffers. Where a step needs more room (a rebuild that
finds more pairs, or more newly broken bonds than the buffers can take), ``advance`` stops in
the middle of that step, says in counts[NEEDED] how much room it needs and in counts[STAGE]
where it stopped, and returns; the caller grows the buffers and calls again, and the step
resumes where it stopped. Nothing is lost and nothing is done twice, so the results do not
depend on the buffers' capacity.
"""

import numba as nb
import numpy as np

from lsmstudy.kernels import state as _state
from lsmstudy.kernels.bonds import accumulate_bond_forces, slot_geometry, slot_springs
from lsmstudy.kernels.contacts import (
    accumulate_contact_forces,
    build_pairs,
    friction_cap,
    friction_power,
    skin_exceeded,
)
from lsmstudy.kernels.jit import JIT
from lsmstudy.kernels.state import (
    ACC_ABSORBED,
    ACC_ABSORBED_PENDING,
    ACC_BREAKS,
    ACC_CONTACT,
    ACC_DAMPING,
    ACC_FRACTURE,
    ACC_FRICTION,
    ACC_PISTON,
    ACC_PISTON_FORCE,
    BOOKED_IS_INPUT,
    GUARD_ERROR,
    GUARD_MAX,
    GUARD_STOP,
    GUARD_TOLERANCE,
    MEASURED,
    N_BOOKED,
    N_CAND,
    N_MAIN,
    N_PAIRS,
    N_REBUILDS,
    N_STEPS,
    N_STRIPS,
    NEEDED,
    REBUILD,
    STAGE,
    STAGE_BONDS,
    STAGE_BREAKS,
    STAGE_PAIRS,
    STAGE_START,
    Books,
)

# the ledger's arithmetic, written once in kernels.state (plain Python for the Python samples)
booked_value = nb.njit(inline="always", **JIT)(_state.booked_value)
ledger_error = nb.njit(inline="always", **JIT)(_state.ledger_error)


@nb.njit(parallel=True, **JIT)
def kick(vx, vy, om, fx, fy, tq, inv_mass, h, inertia_ratio, rotation):
    """v += h F / m (and omega += h tau / I, I = m / inertia_ratio)."""
    for i in nb.prange(vx.shape[0]):
        a = h * inv_mass[i]
        vx[i] += a * fx[i]
        vy[i] += a * fy[i]
        if rotation:
            om[i] += a * inertia_ratio * tq[i]


@nb.njit(parallel=True, **JIT)
def kick_drift_clear(x, y, th, vx, vy, om, fx, fy, tq, inv_mass, h, inertia_ratio, dt, rotation):
    """The first half of a step in one pass: v += h F/m, x += dt v; forces set to zero."""
    for i in nb.prange(x.shape[0]):
        a = h * inv_mass[i]
        vx[i] += a * fx[i]
        vy[i] += a * fy[i]
        x[i] += dt * vx[i]
        y[i] += dt * vy[i]
        fx[i] = 0.0
        fy[i] = 0.0
        if rotation:
            om[i] += a * inertia_ratio * tq[i]
            th[i] += dt * om[i]
            tq[i] = 0.0


@nb.njit(**JIT)
def kinetic_energy(particles, consts, rotation):
    """Translational and rotational kinetic energy (Particles, Constants): the target's mass,
    and a flyer of another material's for its particles [0, consts.flyer_end).

    Serial on purpose: a parallel reduction's order depends on the thread count, and the
    outputs are the same to the bit for any number of threads.
    """
    vx, vy, om = particles.vx, particles.vy, particles.omega
    fe = consts.flyer_end
    e = _kinetic_range(fe, vx.shape[0], vx, vy, om, consts.mass, consts.inertia, rotation)
    if fe > 0:
        e += _kinetic_range(0, fe, vx, vy, om, consts.flyer_mass, consts.flyer_inertia, rotation)
    return e


@nb.njit(**JIT)
def _kinetic_range(lo, hi, vx, vy, om, mass, inertia, rotation):
    e = 0.0
    for i in range(lo, hi):
        e += vx[i] * vx[i] + vy[i] * vy[i]
    e *= 0.5 * mass
    if rotation:
        r = 0.0
        for i in range(lo, hi):
            r += om[i] * om[i]
        e += 0.5 * inertia * r
    return e


@nb.njit(parallel=True, **JIT)
def _collect_breaks(slots, chunk_breaks, start, found):
    """found[start[c]:start[c + 1]] = the slots of chunk c broken in this step (state 2 -> 0),
    direction by direction, site by site; the chunks in parallel."""
    chunk_rows, n_cols, state = slots.chunk_rows, slots.n_cols, slots.state
    n = state.shape[0] // 3
    for c in nb.prange(chunk_rows.shape[0] - 1):
        if chunk_breaks[c] == 0:
            continue
        m = start[c]
        for k in range(3):
            for i in range(chunk_rows[c] * n_cols, chunk_rows[c + 1] * n_cols):
                b = k * n + i
                if state[b] == 2:
                    state[b] = 0
                    found[m] = b
                    m += 1
        chunk_breaks[c] = 0


@nb.njit(**JIT)
def process_breaks(slots, pairs, particles, consts, chunk_breaks, step, rotation):
    """Hand bonds broken in this step (state 2) to the contact list at once, and record how
    and when each broke.

    Both ends become candidates (their skin reference is their present position). The caller
    has made sure the pair buffers have room. The chunks are searched in parallel, and the
    bonds handed over in chunk order (the same list on any number of threads). Each broken
    slot gets slots.break_step = ``step`` and slots.break_tension = w E_n / (w E_n + E_s) of
    the geometry it broke in (w = consts.tension_weight): the positions have not moved since
    the bond pass, so this is what the criterion counted, split into its tensile and shear
    parts (docs/model.md section 4).
    """
    bond_j, bond_image = slots.bond_j, slots.bond_image
    th = particles.theta
    is_cand, cand, ref_x, ref_y = pairs.is_cand, pairs.cand, pairs.ref_x, pairs.ref_y
    pair_i, pair_j, counts = pairs.pair_i, pairs.pair_j, pairs.counts
    x, y = particles.x, particles.y
    n = x.shape[0]
    n_chunks = chunk_breaks.shape[0]
    start = np.zeros(n_chunks + 1, np.int64)
    for c in range(n_chunks):
        start[c + 1] = start[c] + chunk_breaks[c]
    found = np.empty(start[n_chunks], np.int64)
    _collect_breaks(slots, chunk_breaks, start, found)
    n_cand = counts[N_CAND]
    n_pairs = counts[N_PAIRS]
    for q in range(found.shape[0]):
        b = found[q]
        i = b % n
        j = np.int64(bond_j[b])
        _, _, _, dn, ds = slot_geometry(
            b, n, bond_j, bond_image, x, y, th, consts.y_period, consts.l0, rotation
        )
        k_n, k_s = slot_springs(i, consts)
        dnt = max(dn, 0.0)
        e_n = consts.tension_weight * (0.5 * k_n * dnt * dnt)  # the criterion's share
        e_s = 0.5 * k_s * ds * ds
        slots.break_step[b] = step
        slots.break_tension[b] = e_n / (e_n + e_s) if e_n + e_s > 0.0 else 0.0
        for p in (i, j):
            if not is_cand[p]:
                is_cand[p] = True
                cand[n_cand] = p
                n_cand += 1
                ref_x[p] = x[p]
                ref_y[p] = y[p]
        pair_i[n_pairs] = min(i, j)
        pair_j[n_pairs] = max(i, j)
        n_pairs += 1
    counts[N_CAND] = n_cand
    counts[N_PAIRS] = n_pairs
    # the pairs added since the rebuild are done serially: past a quarter of the strip-ordered
    # list and 1,024, the next step rebuilds it (in strips)
    if 4 * (n_pairs - counts[N_MAIN]) > counts[N_MAIN] + 4096:
        counts[REBUILD] = 1


@nb.njit(**JIT)
def rebuild_pairs(pairs, particles, slots, consts):
    """Rebuild the pair list; False (and counts[NEEDED] or counts[ROOM] set) where the buffers
    or the search's scratch are too small."""
    counts = pairs.counts
    n, n_strips = build_pairs(pairs, particles, slots, consts.y_period, consts.l0 + consts.skin)
    if n < 0:
        return False  # counts[ROOM]: the search's scratch is to grow
    if n > pairs.pair_i.shape[0]:
        counts[NEEDED] = n
        return False
    counts[N_PAIRS] = n
    counts[N_MAIN] = n
    counts[N_STRIPS] = n_strips
    counts[N_REBUILDS] += 1
    counts[REBUILD] = 0
    return True


@nb.njit(**JIT)
def boundary_forces(fx, vx, rear_idx, rear_impedance):
    """The rear dashpot, F = -Z v_x per particle of the rear row (Z = rho c_L d)."""
    if rear_impedance > 0.0:
        for q in range(rear_idx.shape[0]):
            p = rear_idx[q]
            fx[p] -= rear_impedance * vx[p]


@nb.njit(**JIT)
def rear_dashpot_power(particles, boundary, consts):
    """(P, W) of the rear dashpot after the second half-kick: its force -Z v' on the half-step
    velocity v' = v - h F / m, P = Z v' v (velocity Verlet makes it do the work dt P in all),
    and W, what the next half-kick has yet to do, the same with v + (h/2) F / m in place of v,
    times h."""
    vx, fx, inv_mass = particles.vx, particles.fx, particles.inv_mass
    h = 0.5 * consts.dt
    power = 0.0
    ahead = 0.0
    for q in range(boundary.rear_idx.shape[0]):
        p = boundary.rear_idx[q]
        force = consts.rear_impedance * (vx[p] - h * inv_mass[p] * fx[p])
        power += force * vx[p]
        ahead += force * (vx[p] + 0.5 * h * inv_mass[p] * fx[p])
    return power, h * ahead


@nb.njit(**JIT)
def advance(
    n_steps,
    particles,
    slots,
    pairs,
    consts,
    boundary,
    books,
    guard,
    guard_every,
    rotation,
    fracture,
    contacts,
    measure,
    damping=None,
):
    """Run up to n_steps steps; returns how many were completed.

    Bundles (``kernels.state``): Particles, Slots, Contacts, Constants, Boundary, Books. F must
    hold the forces of the present state on entry (see ``recompute_forces``). It returns early,
    with counts[NEEDED] > 0, when the pair buffers are too small (see the module docstring),
    and with counts[GUARD_STOP] = 1 when the energy error, checked every ``guard_every``
    completed steps (0: never), exceeds guard[GUARD_TOLERANCE] or is not finite. With
    ``measure`` the last step's bond pass fills books.chunk_sums (and counts[MEASURED]).
    """
    x, y, th, vx, vy, om, fx, fy, tq, inv_mass = particles
    # the bond pass is compiled for ``rotation`` and ``damping`` as literals where the caller
    # gives them so (kernels.jit.call_literal); every other kernel takes rotation as a run-time
    # bool, and is compiled once for both values
    rot = bool(rotation)
    counts = pairs.counts
    acc, chunk_fracture, chunk_breaks = books.acc, books.chunk_fracture, books.chunk_breaks
    chunk_damping = books.chunk_damping
    piston_idx, rear_idx = boundary
    dt = consts.dt
    h = 0.5 * dt
    inertia_ratio = consts.mass / consts.inertia
    ft_cap = friction_cap(consts.mass, dt)
    n_chunks = chunk_fracture.shape[0]
    done = 0
    steps = counts[N_STEPS]
    while done < n_steps:
        if counts[STAGE] == STAGE_START:
            kick_drift_clear(
                x=x,
                y=y,
                th=th,
                vx=vx,
                vy=vy,
                om=om,
                fx=fx,
                fy=fy,
                tq=tq,
                inv_mass=inv_mass,
                h=h,
                inertia_ratio=inertia_ratio,
                dt=dt,
                rotation=rot,
            )
            if contacts and skin_exceeded(
                pairs.cand, counts[N_CAND], x, y, pairs.ref_x, pairs.ref_y, 0.5 * consts.skin
            ):
                counts[REBUILD] = 1
            counts[STAGE] = STAGE_PAIRS
        if counts[STAGE] == STAGE_PAIRS:
            if (
                contacts
                and counts[REBUILD] == 1
                and not rebuild_pairs(pairs, particles, slots, consts)
            ):
                return done  # counts[NEEDED] or counts[ROOM] > 0
            counts[STAGE] = STAGE_BONDS
        if counts[STAGE] == STAGE_BONDS:
            if fracture:
                for c in range(n_chunks):
                    chunk_fracture[c] = 0.0
            last = measure and done + 1 == n_steps
            accumulate_bond_forces(
                slots, particles, consts, books, rotation, fracture, last, damping
            )
            if last:
                counts[MEASURED] = steps + 1
            if fracture:
                for c in range(n_chunks):
                    acc[ACC_FRACTURE] += chunk_fracture[c]
            if consts.gamma > 0.0:
                # the bond dashpots' dissipation, booked by the bond pass (see
                # bonds.accumulate_bond_forces): in chunk order, over h
                d = 0.0
                for c in range(n_chunks):
                    d += chunk_damping[c]
                acc[ACC_DAMPING] += h * d
            counts[STAGE] = STAGE_BREAKS
        # STAGE_BREAKS: newly broken bonds to the pair list, then the rest of the step
        if fracture:
            n_new = 0
            for c in range(n_chunks):
                n_new += chunk_breaks[c]
            if n_new > 0:
                if counts[N_PAIRS] + n_new > pairs.pair_i.shape[0]:
                    counts[NEEDED] = counts[N_PAIRS] + n_new
                    return done
                acc[ACC_BREAKS] += n_new
                process_breaks(slots, pairs, particles, consts, chunk_breaks, steps + 1, rot)
        if contacts and counts[N_PAIRS] > 0:
            acc[ACC_CONTACT] = accumulate_contact_forces(pairs, particles, consts, ft_cap, rot)
        else:
            acc[ACC_CONTACT] = 0.0
        boundary_forces(fx, vx, rear_idx, consts.rear_impedance)
        f_piston = 0.0
        for q in range(piston_idx.shape[0]):
            f_piston -= fx[piston_idx[q]]
        kick(vx, vy, om, fx, fy, tq, inv_mass, h, inertia_ratio, rot)
        if consts.rear_impedance > 0.0:
            p_rear, ahead = rear_dashpot_power(particles, boundary, consts)
            acc[ACC_ABSORBED] += dt * p_rear
            acc[ACC_ABSORBED_PENDING] = ahead
        if piston_idx.shape[0] > 0:
            acc[ACC_PISTON] += h * consts.piston_velocity * (f_piston + acc[ACC_PISTON_FORCE])
            acc[ACC_PISTON_FORCE] = f_piston
        if contacts and consts.mu > 0.0 and counts[N_PAIRS] > 0:
            acc[ACC_FRICTION] += dt * friction_power(pairs, particles, consts, rot)
        counts[STAGE] = STAGE_START
        done += 1
        steps += 1
        counts[N_STEPS] = steps
        if guard_every > 0 and steps % guard_every == 0:
            guard[GUARD_ERROR] = energy_error(particles, slots, pairs, consts, books, guard, rot)
            if not guard[GUARD_ERROR] <= guard[GUARD_TOLERANCE]:  # NaN fails too
                counts[GUARD_STOP] = 1
                return done
    return done


@nb.njit(**JIT)
def _chunk_energy(lo, hi, x, y, th, vx, vy, om, bond_j, bond_image, state, consts, rotation):
    """Kinetic energy of particles lo..hi-1 plus the strain energy of the intact slots they own
    (``state_energy``'s part of one chunk)."""
    l0, width, mass, inertia = consts.l0, consts.y_period, consts.mass, consts.inertia
    fe = consts.flyer_end
    n = x.shape[0]
    e_kin = 0.0
    e_rot = 0.0
    f_kin = 0.0  # a flyer of another material's particles [0, fe)
    f_rot = 0.0
    u = 0.0
    for i in range(lo, hi):
        if i < fe:
            f_kin += vx[i] * vx[i] + vy[i] * vy[i]
            if rotation:
                f_rot += om[i] * om[i]
        else:
            e_kin += vx[i] * vx[i] + vy[i] * vy[i]
            if rotation:
                e_rot += om[i] * om[i]
        k_n, k_s = slot_springs(i, consts)
        for q in range(3):
            b = q * n + i
            if state[b] != 1:
                continue
            _, _, _, dn, ds = slot_geometry(b, n, bond_j, bond_image, x, y, th, width, l0, rotation)
            u += 0.5 * k_n * dn * dn + 0.5 * k_s * ds * ds
    part = 0.5 * mass * e_kin + 0.5 * inertia * e_rot + u
    if fe > lo:
        part += 0.5 * consts.flyer_mass * f_kin + 0.5 * consts.flyer_inertia * f_rot
    return part


@nb.njit(parallel=True, **JIT)
def state_energy(particles, slots, consts, rotation):
    """Kinetic energy plus the intact bonds' strain energy, summed chunk by chunk of rows.

    The chunks are the bond kernel's (bounds from the geometry alone) and their partial sums
    are added in chunk order, so the result is the same to the bit on any thread count; the
    chunks run in parallel. A chunk holds its rows' particles and the slots they own.
    """
    x, y, th, vx, vy, om = (
        particles.x,
        particles.y,
        particles.theta,
        particles.vx,
        particles.vy,
        particles.omega,
    )
    bond_j, bond_image, state = slots.bond_j, slots.bond_image, slots.state
    chunk_rows, n_cols = slots.chunk_rows, slots.n_cols
    n_chunks = chunk_rows.shape[0] - 1
    part = np.zeros(n_chunks)
    # the chunk's loop in a kernel of its own: numba's parfor passes then see only this loop
    # (they were 2.3 s of a cold compile over the loop's inlined geometry: --profile)
    for c in nb.prange(n_chunks):
        part[c] = _chunk_energy(
            chunk_rows[c] * n_cols,
            chunk_rows[c + 1] * n_cols,
            x,
            y,
            th,
            vx,
            vy,
            om,
            bond_j,
            bond_image,
            state,
            consts,
            rotation,
        )
    total = 0.0
    for c in range(n_chunks):
        total += part[c]
    return total


@nb.njit(**JIT)
def energy_error(particles, slots, pairs, consts, books, guard, rotation):
    """|total - initial - input| / max(initial + input): the ledger's error now.

    The total sums the ledger's "state" terms (kinetic, and the strain of the bonds and of the
    contacts as of the last force evaluation: ``state_energy``) and its booked terms, the input
    its "input" terms (``kernels.state``); guard[GUARD_E0] is the initial total and
    guard[GUARD_SCALE] the running scale, both updated here, and guard[GUARD_MAX] the largest
    error seen.
    """
    acc = books.acc
    total = state_energy(particles, slots, consts, rotation) + acc[ACC_CONTACT]
    work = 0.0
    for q in range(N_BOOKED):
        value = booked_value(acc, q)
        if BOOKED_IS_INPUT[q]:
            work += value
        else:
            total += value
    err = ledger_error(total, work, guard)
    guard[GUARD_MAX] = max(guard[GUARD_MAX], err)
    return err


@nb.njit(**JIT)
def recompute_forces(
    particles, slots, pairs, consts, boundary, books, rotation, contacts, damping=None
):
    """Forces of the present state, without fracture (the start of a run, or after an edit).

    Uses the pair list as it stands (build it first with ``rebuild_pairs``); books the
    contacts' strain energy and the external force on the piston.
    """
    fx, fy, tq = particles.fx, particles.fy, particles.tau
    acc = books.acc
    rot = bool(rotation)  # run-time for all but the bond pass (see ``advance``)
    ft_cap = friction_cap(consts.mass, consts.dt)
    fx[:] = 0.0
    fy[:] = 0.0
    tq[:] = 0.0
    scratch = Books(
        acc,
        np.zeros_like(books.chunk_fracture),
        np.zeros_like(books.chunk_breaks),
        books.chunk_sums,
        books.row_virial,
        books.slot_damping,
        np.zeros_like(books.chunk_damping),
    )
    # the dashpots' new forces go to books.slot_damping; what they will dissipate is booked by
    # the next bond pass, and nothing here (what the ledger reports does not move): the old
    # forces' next half-kick is not to come
    # bool(): a literal fracture or energy flag would compile a second copy of the bond pass
    # (numba specialises a call on Literal[bool]); advance passes run-time ones, of type bool
    no, yes = bool(False), bool(True)  # noqa: UP018
    accumulate_bond_forces(slots, particles, consts, scratch, rotation, no, yes, damping)
    pairs.counts[MEASURED] = pairs.counts[N_STEPS]
    acc[ACC_CONTACT] = 0.0
    if contacts and pairs.counts[N_PAIRS] > 0:
        acc[ACC_CONTACT] = accumulate_contact_forces(pairs, particles, consts, ft_cap, rot)
    boundary_forces(fx, particles.vx, boundary.rear_idx, consts.rear_impedance)
    f_piston = 0.0
    for q in range(boundary.piston_idx.shape[0]):
        f_piston -= fx[boundary.piston_idx[q]]
    acc[ACC_PISTON_FORCE] = f_piston
    # the rear dashpot's new force: only its next half-kick is still to come. Book it and keep
    # it pending (what the ledger reports does not move), dropping the old force's pending part
    if consts.rear_impedance > 0.0:
        _, ahead = rear_dashpot_power(particles, boundary, consts)
        acc[ACC_ABSORBED] += ahead - acc[ACC_ABSORBED_PENDING]
        acc[ACC_ABSORBED_PENDING] = ahead
