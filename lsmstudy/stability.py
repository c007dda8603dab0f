"""The largest stable time-step factor of velocity Verlet on the lattice (MODEL.md section 7).

Verlet is stable for omega_max dt < 2, with omega_max the lattice's highest normal-mode
frequency. It comes from the 3x3 dynamical matrix of the perfect triangular lattice, degrees of
freedom (u_x, u_y, theta) per particle, over the Brillouin zone. Linearised bond (direction e,
tangent t, Bloch phase p = exp(i k . R)):
    delta_n = e . u (p - 1),  delta_s = t . u (p - 1) - (d/2) theta (1 + p)
so K(k) = sum over the 3 bond directions of k_n g_n^H g_n + k_s g_s^H g_s and omega^2 are the
eigenvalues of M^-1/2 K M^-1/2, M = diag(m, m, I).

A bond dashpot (gamma = 2 zeta sqrt(k_n m / 2), along n, on the half-step velocities) lowers the
limit, and not by the single-oscillator formula omega dt < 2 (sqrt(1 + zeta^2) - zeta): the
dashpot's matrix C(k) = gamma sum_b g_n^H g_n is not proportional to K(k), and the lattice's
fastest translational modes feel more damping than zeta says. The exact limit comes from the
update itself. With the state (u_n, v_{n-1/2}), mass-scaled K~ = M^-1/2 K M^-1/2 and C~ likewise,
velocity Verlet with the dashpot on v_{n+1/2} is
    v' = (1 - dt C~) v - dt K~ u,   u' = u + dt v'
so the amplification matrix is A = [[1 - dt^2 K~, dt (1 - dt C~)], [-dt K~, 1 - dt C~]], and the
largest stable dt is where max over k of the spectral radius of A(k) reaches 1 (found by
bisection). For alumina it gives C = 0.731, 0.621 and 0.401 at zeta = 0.1, 0.2 and 0.5, against
0.784, 0.710 and 0.535 from the single-oscillator formula (which let a run at 0.99 of it with
zeta = 0.5 blow up).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .materials import Springs


def _dynamical_matrices(springs: Springs, rotation: bool, n_k: int):
    """Mass-scaled stiffness K~(k) and unit-gamma dashpot C~(k) on an n_k x n_k grid of the
    reciprocal cell (it holds the zone's corner and edge centres): two [n_k^2, dofs, dofs]."""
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
    cmat = np.zeros_like(kmat)
    for b in range(3):
        p = phase[:, b]
        gn = np.zeros((k.shape[0], dofs), complex)
        gs = np.zeros((k.shape[0], dofs), complex)
        gn[:, 0:2] = e[b] * (p - 1)[:, None]
        gs[:, 0:2] = t[b] * (p - 1)[:, None]
        if rotation:
            gs[:, 2] = -(d / 2) * (1 + p)
        nn = np.conj(gn)[:, :, None] * gn[:, None, :]
        kmat += springs.k_n * nn
        kmat += springs.k_s * np.conj(gs)[:, :, None] * gs[:, None, :]
        cmat += nn
    minv = np.array([1 / springs.mass, 1 / springs.mass, 1 / springs.inertia])[:dofs] ** 0.5
    scale = minv[None, :, None] * minv[None, None, :]
    return kmat * scale, cmat * scale


def lattice_frequencies(springs: Springs, rotation: bool = True, n_k: int = 48) -> np.ndarray:
    """omega (rad/s) of all branches on an n_k x n_k grid of the reciprocal cell: [n_k^2, 3]."""
    dyn, _ = _dynamical_matrices(springs, rotation, n_k)
    w2 = np.linalg.eigvalsh(dyn)
    return np.sqrt(np.clip(w2, 0, None))


def spectral_radius(
    springs: Springs, factor: float, rotation: bool = True, damping_ratio: float = 0.0, n_k=48
) -> float:
    """Largest |eigenvalue| over the grid of damped velocity Verlet's amplification matrix at
    dt = factor d / c_L (see the module docstring); above 1, some mode grows."""
    kt, ct = _dynamical_matrices(springs, rotation, n_k)
    return _radius(kt, ct, factor * springs.d / springs.c_l, _gamma(springs, damping_ratio))


def _gamma(springs: Springs, damping_ratio: float) -> float:
    return 2.0 * damping_ratio * math.sqrt(springs.k_n * springs.mass / 2.0)


def _radius(kt: np.ndarray, ct: np.ndarray, dt: float, gamma: float) -> float:
    n = kt.shape[1]
    eye = np.eye(n)
    damp = eye - dt * gamma * ct
    amp = np.empty((kt.shape[0], 2 * n, 2 * n), complex)
    amp[:, :n, :n] = eye - dt * dt * kt
    amp[:, :n, n:] = dt * damp
    amp[:, n:, :n] = -dt * kt
    amp[:, n:, n:] = damp
    return float(np.abs(np.linalg.eigvals(amp)).max())


@lru_cache(maxsize=64)
def max_time_step_factor(
    springs: Springs, rotation: bool = True, damping_ratio: float = 0.0
) -> float:
    """Largest C (dt = C d / c_L) for which velocity Verlet is stable on this lattice.

    Undamped: 2 / (omega_max d / c_L), exactly. Damped: the C at which the spectral radius of
    the damped update first exceeds 1, by bisection to 1e-6 relative (the radius is computed to
    about 1e-7 near a double eigenvalue, which the tolerance covers).
    """
    w_max = float(lattice_frequencies(springs, rotation).max())
    undamped = 2.0 / (w_max * springs.d / springs.c_l)
    if damping_ratio == 0.0:
        return undamped
    kt, ct = _dynamical_matrices(springs, rotation, 48)
    gamma = _gamma(springs, damping_ratio)
    to_dt = springs.d / springs.c_l
    lo, hi = 0.0, undamped
    while hi - lo > 1e-6 * undamped:
        mid = 0.5 * (lo + hi)
        if _radius(kt, ct, mid * to_dt, gamma) <= 1.0 + 1e-6:
            lo = mid
        else:
            hi = mid
    return lo
