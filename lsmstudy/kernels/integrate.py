"""Velocity Verlet for translation and rotation, and the step loop (MODEL.md section 7).

    v_{n+1/2} = v_n + (dt/2) F_n / m,   x_{n+1} = x_n + dt v_{n+1/2}
    F_{n+1} = F(x_{n+1}, v_{n+1/2}),     v_{n+1} = v_{n+1/2} + (dt/2) F_{n+1} / m
and the same for (theta, omega, tau, I). A particle with inv_mass 0 (a piston row, an absent
site) keeps its velocity. ``acc`` books the energy that leaves or enters the particles:
    acc[0] fracture, acc[1] friction, acc[2] bond damping, acc[3] absorbed by the rear dashpot,
    acc[4] work done by the piston, acc[5] bonds broken, acc[6] contact strain energy (last
    step), acc[7] external force on the piston at the last step (for the trapezoid rule)
"""

import numba as nb
import numpy as np

from . import JIT
from .bonds import accumulate_bond_forces, bond_damping_power
from .contacts import (
    accumulate_contact_forces,
    build_pairs,
    friction_cap,
    friction_power,
    skin_exceeded,
)

(
    ACC_FRACTURE,
    ACC_FRICTION,
    ACC_DAMPING,
    ACC_ABSORBED,
    ACC_PISTON,
    ACC_BREAKS,
    ACC_CONTACT,
    ACC_PISTON_FORCE,
) = range(8)
N_ACC = 8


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
def kinetic_energy(vx, vy, om, mass, inertia, rotation):
    """Translational and rotational kinetic energy (equal masses).

    Serial on purpose: a parallel reduction's order depends on the thread count, and the
    outputs are the same to the bit for any number of threads.
    """
    e = 0.0
    for i in range(vx.shape[0]):
        e += vx[i] * vx[i] + vy[i] * vy[i]
    e *= 0.5 * mass
    if rotation:
        r = 0.0
        for i in range(om.shape[0]):
            r += om[i] * om[i]
        e += 0.5 * inertia * r
    return e


@nb.njit(**JIT)
def process_breaks(
    chunk_rows,
    n_cols,
    chunk_breaks,
    bond_j,
    state,
    is_cand,
    cand,
    n_cand,
    x,
    y,
    ref_x,
    ref_y,
    pair_i,
    pair_j,
    n_pairs,
):
    """Hand bonds broken in this step (state 2) to the contact list at once.

    Both ends become candidates (their skin reference is their present position). The caller
    has made room in the pair buffers. Returns (n_cand, n_pairs).
    """
    n = x.shape[0]
    for c in range(chunk_rows.shape[0] - 1):
        if chunk_breaks[c] == 0:
            continue
        chunk_breaks[c] = 0
        for k in range(3):
            for i in range(chunk_rows[c] * n_cols, chunk_rows[c + 1] * n_cols):
                b = k * n + i
                if state[b] != 2:
                    continue
                state[b] = 0
                j = np.int64(bond_j[b])
                for p in (np.int64(i), j):
                    if not is_cand[p]:
                        is_cand[p] = True
                        cand[n_cand] = p
                        n_cand += 1
                        ref_x[p] = x[p]
                        ref_y[p] = y[p]
                pair_i[n_pairs] = min(i, j)
                pair_j[n_pairs] = max(i, j)
                n_pairs += 1
    return n_cand, n_pairs


@nb.njit(**JIT)
def grown(a, size):
    out = np.zeros(size, a.dtype)
    out[: a.shape[0]] = a
    return out


@nb.njit(**JIT)
def rebuild_pairs(
    cand, counts, x, y, width, cutoff, bond_j, state, pair_i, pair_j, pair_ft, ref_x, ref_y
):
    """Rebuild the pair list, growing its buffers as needed; returns the buffers."""
    n = build_pairs(
        cand, counts[0], x, y, width, cutoff, bond_j, state, pair_i, pair_j, ref_x, ref_y
    )
    if n < 0:
        size = 2 * (-n) + 64
        pair_i = np.zeros(size, pair_i.dtype)
        pair_j = np.zeros(size, pair_j.dtype)
        pair_ft = np.zeros(size)
        n = build_pairs(
            cand, counts[0], x, y, width, cutoff, bond_j, state, pair_i, pair_j, ref_x, ref_y
        )
    counts[1] = n
    counts[2] += 1
    return pair_i, pair_j, pair_ft


@nb.njit(**JIT)
def boundary_forces(fx, vx, rear_idx, rear_impedance):
    """The rear dashpot, F = -Z v_x per particle of the rear row (Z = rho c_L d)."""
    if rear_impedance > 0.0:
        for q in range(rear_idx.shape[0]):
            p = rear_idx[q]
            fx[p] -= rear_impedance * vx[p]


@nb.njit(**JIT)
def advance(
    n_steps, dt, x, y, th, vx, vy, om, fx, fy, tq, inv_mass,
    row_start, n_rows, n_cols, chunk_rows, bond_j, bond_image, state, e_break,
    is_cand, cand, counts, ref_x, ref_y, pair_i, pair_j, pair_ft,
    piston_idx, rear_idx, acc, chunk_fracture, chunk_breaks,
    k_n, k_s, l0, mass, inertia, width, gamma, rotation, fracture, contacts,
    mu, v_eps, skin, rear_impedance, piston_velocity,
):  # fmt: skip
    """Run n_steps steps; returns the pair buffers (grown if they overflowed).

    counts = [n_cand, n_pairs, n_rebuilds]; n_pairs < 0 asks for a rebuild. F must hold the
    forces of the present state on entry (see ``recompute_forces``).
    """
    h = 0.5 * dt
    inertia_ratio = mass / inertia
    ft_cap = friction_cap(mass, dt)
    cutoff = l0 + skin
    n_chunks = chunk_rows.shape[0] - 1
    for _ in range(n_steps):
        kick_drift_clear(x, y, th, vx, vy, om, fx, fy, tq, inv_mass, h, inertia_ratio, dt, rotation)
        if contacts and (
            counts[1] < 0 or skin_exceeded(cand, counts[0], x, y, ref_x, ref_y, 0.5 * skin)
        ):
            pair_i, pair_j, pair_ft = rebuild_pairs(
                cand,
                counts,
                x,
                y,
                width,
                cutoff,
                bond_j,
                state,
                pair_i,
                pair_j,
                pair_ft,
                ref_x,
                ref_y,
            )
        if fracture:
            for c in range(n_chunks):
                chunk_fracture[c] = 0.0
        accumulate_bond_forces(
            row_start,
            n_rows,
            n_cols,
            chunk_rows,
            bond_j,
            bond_image,
            state,
            e_break,
            x,
            y,
            th,
            vx,
            vy,
            fx,
            fy,
            tq,
            k_n,
            k_s,
            l0,
            width,
            gamma,
            rotation,
            fracture,
            chunk_fracture,
            chunk_breaks,
        )
        if fracture:
            n_new = 0
            for c in range(n_chunks):
                acc[ACC_FRACTURE] += chunk_fracture[c]
                n_new += chunk_breaks[c]
            if n_new > 0:
                acc[ACC_BREAKS] += n_new
                if counts[1] + n_new > pair_i.shape[0]:
                    size = 2 * (counts[1] + n_new) + 64
                    pair_i = grown(pair_i, size)
                    pair_j = grown(pair_j, size)
                    pair_ft = grown(pair_ft, size)
                counts[0], counts[1] = process_breaks(
                    chunk_rows,
                    n_cols,
                    chunk_breaks,
                    bond_j,
                    state,
                    is_cand,
                    cand,
                    counts[0],
                    x,
                    y,
                    ref_x,
                    ref_y,
                    pair_i,
                    pair_j,
                    counts[1],
                )
        if gamma > 0.0:
            acc[ACC_DAMPING] += dt * bond_damping_power(
                bond_j, bond_image, state, x, y, vx, vy, width, gamma
            )
        if contacts and counts[1] > 0:
            acc[ACC_CONTACT] = accumulate_contact_forces(
                counts[1],
                pair_i,
                pair_j,
                pair_ft,
                x,
                y,
                vx,
                vy,
                om,
                fx,
                fy,
                tq,
                k_n,
                l0,
                width,
                mu,
                v_eps,
                ft_cap,
                rotation,
            )
        else:
            acc[ACC_CONTACT] = 0.0
        boundary_forces(fx, vx, rear_idx, rear_impedance)
        f_piston = 0.0
        for q in range(piston_idx.shape[0]):
            f_piston -= fx[piston_idx[q]]
        kick(vx, vy, om, fx, fy, tq, inv_mass, h, inertia_ratio, rotation)
        if rear_impedance > 0.0:
            p_rear = 0.0
            for q in range(rear_idx.shape[0]):
                p = rear_idx[q]
                # the dashpot force (of the half-step velocity) times the full-step velocity
                p_rear += rear_impedance * (vx[p] - h * inv_mass[p] * fx[p]) * vx[p]
            acc[ACC_ABSORBED] += dt * p_rear
        if piston_idx.shape[0] > 0:
            acc[ACC_PISTON] += h * piston_velocity * (f_piston + acc[ACC_PISTON_FORCE])
            acc[ACC_PISTON_FORCE] = f_piston
        if contacts and mu > 0.0 and counts[1] > 0:
            acc[ACC_FRICTION] += dt * friction_power(
                counts[1], pair_i, pair_j, pair_ft, x, y, vx, vy, om, l0, width, rotation
            )
    return pair_i, pair_j, pair_ft


@nb.njit(**JIT)
def recompute_forces(
    x, y, th, vx, vy, om, fx, fy, tq, row_start, n_rows, n_cols, chunk_rows, bond_j,
    bond_image, state, e_break, counts, pair_i, pair_j, pair_ft, rear_idx, k_n, k_s, l0,
    width, gamma, rotation, contacts, mu, v_eps, mass, dt, rear_impedance,
):  # fmt: skip
    """Forces of the present state, without fracture (the start of a run)."""
    ft_cap = friction_cap(mass, dt)
    fx[:] = 0.0
    fy[:] = 0.0
    tq[:] = 0.0
    n_chunks = chunk_rows.shape[0] - 1
    cf = np.zeros(n_chunks)
    cb = np.zeros(n_chunks, np.int64)
    accumulate_bond_forces(
        row_start,
        n_rows,
        n_cols,
        chunk_rows,
        bond_j,
        bond_image,
        state,
        e_break,
        x,
        y,
        th,
        vx,
        vy,
        fx,
        fy,
        tq,
        k_n,
        k_s,
        l0,
        width,
        gamma,
        rotation,
        False,
        cf,
        cb,
    )
    if contacts and counts[1] > 0:
        accumulate_contact_forces(
            counts[1],
            pair_i,
            pair_j,
            pair_ft,
            x,
            y,
            vx,
            vy,
            om,
            fx,
            fy,
            tq,
            k_n,
            l0,
            width,
            mu,
            v_eps,
            ft_cap,
            rotation,
        )
    boundary_forces(fx, vx, rear_idx, rear_impedance)
