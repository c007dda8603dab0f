"""The largest stable time-step factor of velocity Verlet on the lattice (MODEL.md section 7).

Verlet is stable for omega_max dt < 2, with omega_max the lattice's highest normal-mode
frequency. It comes from the 3x3 dynamical matrix of the perfect triangular lattice, degrees of
freedom (u_x, u_y, theta) per particle, over the Brillouin zone. Linearised bond (direction e,
tangent t, Bloch phase p = exp(i k . R)):
    delta_n = e . u (p - 1),  delta_s = t . u (p - 1) - (d/2) theta (1 + p)
so K(k) = sum over the 3 bond directions of k_n g_n^H g_n + k_s g_s^H g_s and omega^2 are the
eigenvalues of M^-1/2 K M^-1/2, M = diag(m, m, I). A bond dashpot of ratio zeta lowers the
limit to omega dt < 2 (sqrt(1 + zeta^2) - zeta).
"""

from __future__ import annotations

import math

import numpy as np

from .materials import Springs


def lattice_frequencies(springs: Springs, rotation: bool = True, n_k: int = 48) -> np.ndarray:
    """omega (rad/s) of all branches on an n_k x n_k grid of the reciprocal cell: [n_k^2, 3]."""
    d = springs.d
    angles = np.array([math.pi / 2, math.pi / 6, -math.pi / 6])
    e = np.stack([np.cos(angles), np.sin(angles)], 1)
    t = np.stack([-e[:, 1], e[:, 0]], 1)
    a1, a2 = d * e[0], d * e[1]
    basis = np.array([a1, a2])
    recip = 2 * math.pi * np.linalg.inv(basis).T  # rows b1, b2 with a_i . b_j = 2 pi delta
    m = np.arange(n_k) / n_k
    k = (m[:, None, None] * recip[0] + m[None, :, None] * recip[1]).reshape(-1, 2)
    phase = np.exp(1j * (k @ (d * e).T))  # [nk, 3]
    dofs = 3 if rotation else 2
    kmat = np.zeros((k.shape[0], dofs, dofs), complex)
    for b in range(3):
        p = phase[:, b]
        gn = np.zeros((k.shape[0], dofs), complex)
        gs = np.zeros((k.shape[0], dofs), complex)
        gn[:, 0:2] = e[b] * (p - 1)[:, None]
        gs[:, 0:2] = t[b] * (p - 1)[:, None]
        if rotation:
            gs[:, 2] = -(d / 2) * (1 + p)
        kmat += springs.k_n * np.conj(gn)[:, :, None] * gn[:, None, :]
        kmat += springs.k_s * np.conj(gs)[:, :, None] * gs[:, None, :]
    minv = np.array([1 / springs.mass, 1 / springs.mass, 1 / springs.inertia])[:dofs] ** 0.5
    dyn = minv[None, :, None] * kmat * minv[None, None, :]
    w2 = np.linalg.eigvalsh(dyn)
    return np.sqrt(np.clip(w2, 0, None))


def max_time_step_factor(
    springs: Springs, rotation: bool = True, damping_ratio: float = 0.0
) -> float:
    """Largest C (dt = C d / c_L) for which velocity Verlet is stable on this lattice."""
    w_max = float(lattice_frequencies(springs, rotation).max())
    zeta = damping_ratio
    limit = 2.0 * (math.sqrt(1.0 + zeta * zeta) - zeta)
    return limit / (w_max * springs.d / springs.c_l)
