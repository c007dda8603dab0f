"""Intact bonds: normal and shear springs with rotation (MODEL.md sections 3 and 4).

Symbols (per bond b between particles i and j; SI):
    r = x_j - x_i (with the periodic image of j), l = |r|, n = r/l, t = (-n_y, n_x)
    alpha = phi - phi0 (angle of r relative to its rest direction (c0, s0))
    delta_n = l - l0, delta_s = (l0/2) wrap(2 alpha - theta_i - theta_j)
    U = 1/2 k_n delta_n^2 + 1/2 k_s delta_s^2
    F_i = k_n delta_n n + k_s delta_s (l0/l) t,  F_j = -F_i,  tau_i = tau_j = (l0/2) k_s delta_s
Bond state: 1 intact, 0 broken, 2 broken in this step (not yet handed to the contact list).

Bonds are sorted by the lattice row of their first particle and grouped into chunks of whole
rows; a bond of row k touches rows k and k+1 only, so chunks of one parity (each at least two
rows) never write the same particle and run in parallel without atomics. Chunk bounds depend on
the geometry alone, so results are bit-for-bit the same for any number of threads.
"""

import math

import numba as nb
import numpy as np

from . import JIT

PI = math.pi
TWO_PI = 2.0 * math.pi


@nb.njit(inline="always", **JIT)
def rel_angle(sa, ca):
    """atan2(sa, ca) for the small deviations of a loaded bond, exact to round-off.

    A shocked bond turns by a few degrees at most; there the odd series of atan on
    z = sa/ca (|z| <= 0.1, 8 terms, truncation below 1e-17) is several times cheaper than
    libm's atan2. Larger angles take atan2.
    """
    if ca > 0.0 and abs(sa) <= 0.1 * ca:
        z = sa / ca
        z2 = z * z
        p = 1.0 / 17.0
        p = 1.0 / 15.0 - z2 * p
        p = 1.0 / 13.0 - z2 * p
        p = 1.0 / 11.0 - z2 * p
        p = 1.0 / 9.0 - z2 * p
        p = 1.0 / 7.0 - z2 * p
        p = 1.0 / 5.0 - z2 * p
        p = 1.0 / 3.0 - z2 * p
        return z * (1.0 - z2 * p)
    return math.atan2(sa, ca)


@nb.njit(inline="always", **JIT)
def wrap_angle(a):
    """Wrap to (-pi, pi]."""
    if a > PI or a <= -PI:
        a = a - TWO_PI * math.floor((a + PI) / TWO_PI)
        if a <= -PI:
            a += TWO_PI
    return a


@nb.njit(inline="always", **JIT)
def bond_geometry(b, bi, bj, bimg, bc0, bs0, x, y, th, width, l0, rotation):
    """Return (rx, ry, l, delta_n, delta_s) of bond b."""
    i = bi[b]
    j = bj[b]
    rx = x[j] - x[i]
    ry = y[j] + bimg[b] * width - y[i]
    l = math.sqrt(rx * rx + ry * ry)
    c0 = bc0[b]
    s0 = bs0[b]
    alpha = rel_angle(c0 * ry - s0 * rx, c0 * rx + s0 * ry)
    a = 2.0 * alpha
    if rotation:
        a -= th[i] + th[j]
    return rx, ry, l, l - l0, 0.5 * l0 * wrap_angle(a)


@nb.njit(parallel=True, **JIT)
def accumulate_bond_forces(
    chunk_start,
    bi,
    bj,
    bimg,
    bc0,
    bs0,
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
):
    """Add the forces and torques of every intact bond to fx, fy, tq.

    gamma > 0 adds the normal dashpot F_i += gamma ((v_j - v_i) . n) n (velocities as passed).
    With ``fracture`` a bond whose 1/2 k_n max(dn,0)^2 + 1/2 k_s ds^2 reaches e_break[b] breaks
    in this call (state 2) and exerts no force; the energy is added to chunk_fracture[c] and the
    count to chunk_breaks[c].
    """
    n_chunks = chunk_start.shape[0] - 1
    for parity in range(2):
        n_half = (n_chunks - parity + 1) // 2
        for q in nb.prange(n_half):
            c = 2 * q + parity
            e_frac = 0.0
            n_new = 0
            for b in range(chunk_start[c], chunk_start[c + 1]):
                if state[b] != 1:
                    continue
                rx, ry, l, dn, ds = bond_geometry(
                    b, bi, bj, bimg, bc0, bs0, x, y, th, width, l0, rotation
                )
                if fracture:
                    dnt = dn if dn > 0.0 else 0.0
                    e = 0.5 * k_n * dnt * dnt + 0.5 * k_s * ds * ds
                    if e >= e_break[b]:
                        state[b] = 2
                        e_frac += e
                        n_new += 1
                        continue
                i = bi[b]
                j = bj[b]
                inv_l = 1.0 / l
                nx = rx * inv_l
                ny = ry * inv_l
                fn = k_n * dn
                if gamma > 0.0:
                    fn += gamma * ((vx[j] - vx[i]) * nx + (vy[j] - vy[i]) * ny)
                ft = k_s * ds * l0 * inv_l
                gx = fn * nx - ft * ny
                gy = fn * ny + ft * nx
                fx[i] += gx
                fy[i] += gy
                fx[j] -= gx
                fy[j] -= gy
                if rotation:
                    t = 0.5 * l0 * k_s * ds
                    tq[i] += t
                    tq[j] += t
            chunk_fracture[c] += e_frac
            chunk_breaks[c] += n_new


@nb.njit(**JIT)
def bond_energy(bi, bj, bimg, bc0, bs0, state, x, y, th, k_n, k_s, l0, width, rotation):
    """Strain energy stored in the intact bonds."""
    u = 0.0
    for b in range(bi.shape[0]):
        if state[b] != 1:
            continue
        _, _, _, dn, ds = bond_geometry(b, bi, bj, bimg, bc0, bs0, x, y, th, width, l0, rotation)
        u += 0.5 * k_n * dn * dn + 0.5 * k_s * ds * ds
    return u


@nb.njit(**JIT)
def bond_virial_xx(
    bonds, weight, bi, bj, bimg, bc0, bs0, state, x, y, th, k_n, k_s, l0, width, rotation
):
    """Sum over the listed bonds of weight * r_x * F_i,x (the xx virial of those bonds)."""
    s = 0.0
    for q in range(bonds.shape[0]):
        b = bonds[q]
        if state[b] != 1:
            continue
        rx, ry, l, dn, ds = bond_geometry(b, bi, bj, bimg, bc0, bs0, x, y, th, width, l0, rotation)
        nx = rx / l
        ny = ry / l
        gx = k_n * dn * nx - k_s * ds * l0 / l * ny
        s += weight[q] * rx * gx
    return s


def bond_forces_reference(bi, bj, bimg, phi0, state, x, y, th, k_n, k_s, l0, width):
    """Plain-numpy reference of the same formulas (for tests): returns fx, fy, tq, energy."""
    ok = state == 1
    i, j = bi[ok], bj[ok]
    rx = x[j] - x[i]
    ry = y[j] + bimg[ok] * width - y[i]
    l = np.hypot(rx, ry)
    nx, ny = rx / l, ry / l
    phi = np.arctan2(ry, rx)
    psi = 2.0 * phi - 2.0 * phi0[ok] - th[i] - th[j]
    psi = np.angle(np.exp(1j * psi))
    dn = l - l0
    ds = 0.5 * l0 * psi
    gx = k_n * dn * nx - k_s * ds * l0 / l * ny
    gy = k_n * dn * ny + k_s * ds * l0 / l * nx
    n = x.shape[0]
    fx = np.bincount(i, gx, n) - np.bincount(j, gx, n)
    fy = np.bincount(i, gy, n) - np.bincount(j, gy, n)
    t = 0.5 * l0 * k_s * ds
    tq = np.bincount(i, t, n) + np.bincount(j, t, n)
    energy = float(np.sum(0.5 * k_n * dn**2 + 0.5 * k_s * ds**2))
    return fx, fy, tq, energy
