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

from lsmstudy.model.materials import Springs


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
    dt = factor d / c_L (see the module docstring); above 1, some mode grows.

    Public reference: the radius that :func:`max_time_step_factor` bisects on, for a user (and
    the tests) to check a limit at any factor.
    """
    kt, ct = _dynamical_matrices(springs, rotation, n_k)
    return _radius(kt, ct, factor * springs.d / springs.c_l, _gamma(springs, damping_ratio))


def _gamma(springs: Springs, damping_ratio: float) -> float:
    return 2.0 * damping_ratio * math.sqrt(springs.k_n * springs.mass / 2.0)


def _radius(kt: np.ndarray, ct: np.ndarray, dt: float, gamma: float) -> float:
    return float(_radii(kt, ct, dt, gamma).max())


def _radii(kt: np.ndarray, ct: np.ndarray, dt: float, gamma: float) -> np.ndarray:
    """Spectral radius of the damped update at each wavevector [n_k]. Each matrix's eigenvalues
    are its own LAPACK call: a subset of the wavevectors gives the same radii, to the bit."""
    n = kt.shape[1]
    eye = np.eye(n)
    damp = eye - dt * gamma * ct
    amp = np.empty((kt.shape[0], 2 * n, 2 * n), complex)
    amp[:, :n, :n] = eye - dt * dt * kt
    amp[:, :n, n:] = dt * damp
    amp[:, n:, :n] = -dt * kt
    amp[:, n:, n:] = damp
    return np.abs(np.linalg.eigvals(amp)).max(axis=1)


@lru_cache(maxsize=64)
def max_time_step_factor(
    springs: Springs, rotation: bool = True, damping_ratio: float = 0.0
) -> float:
    """Largest C (dt = C d / c_L) for which velocity Verlet is stable on this lattice.

    Undamped: 2 / (omega_max d / c_L), exactly. Damped: the C at which the spectral radius of
    the damped update first exceeds 1, by bisection to 1e-6 relative (the radius is computed to
    about 1e-7 near a double eigenvalue, which the tolerance covers).
    """
    kt, ct = _dynamical_matrices(springs, rotation, 48)
    w2 = np.linalg.eigvalsh(kt)  # the matrices and omega^2 of lattice_frequencies, made once
    w_max = float(np.sqrt(np.clip(w2, 0, None)).max())
    undamped = 2.0 / (w_max * springs.d / springs.c_l)
    if damping_ratio == 0.0:
        return undamped
    gamma = _gamma(springs, damping_ratio)
    return _damped_limit(kt, ct, gamma, springs.d / springs.c_l, undamped, w2.max(axis=1))


# the wavevectors the damped bisection tries first: those whose highest undamped frequency^2
# is at least this share of the highest (the limit's own are within 2 % of it for alumina)
FIRST_SHARE = 0.98


def _damped_limit(kt, ct, gamma: float, to_dt: float, undamped: float, w2=None) -> float:
    """The factor C (dt = C to_dt) at which the damped update's spectral radius first exceeds
    1, by bisection below the undamped limit to 1e-6 relative.

    The bisection runs on the wavevectors of the highest frequencies only (``FIRST_SHARE``),
    then checks its result on all of them; where one of the others is unstable there, it is
    added and the bisection runs again. An unstable step of the subset is unstable on all
    (the same radii, ``_radii``), and the stable steps are all below the result, which is
    stable on all: so the result is that of the bisection on every wavevector (the radius
    falls below 1 + 1e-6 once, going down from the limit), at a fraction of its cost, which
    the matrices' size (the strip's rows) cubes. ``w2``: the highest undamped omega^2 at
    each wavevector, ``eigvalsh(kt).max(axis=1)``, where the caller has it."""
    if w2 is None:
        w2 = np.linalg.eigvalsh(kt).max(axis=1)
    sub = np.flatnonzero(w2 >= FIRST_SHARE * w2.max())
    while True:
        ks, cs = kt[sub], ct[sub]
        lo, hi = 0.0, undamped
        while hi - lo > 1e-6 * undamped:
            mid = 0.5 * (lo + hi)
            if _radius(ks, cs, mid * to_dt, gamma) <= 1.0 + 1e-6:
                lo = mid
            else:
                hi = mid
        over = np.flatnonzero(_radii(kt, ct, lo * to_dt, gamma) > 1.0 + 1e-6)
        if over.size == 0:
            return lo
        sub = np.union1d(sub, over)


def _strip_matrices(
    target: Springs, flyer: Springs, k_interface: float, rotation: bool, rows: int, n_q: int
):
    """Mass-scaled K~(q) and dashpot C~(q) of a strip of ``rows`` flyer rows on ``rows`` target
    rows, periodic in y (Bloch wavenumber q along the rows), free at both ends: [n_q, D, D].

    Row r < rows is the flyer's (its springs, mass and dashpot gamma), the others the target's;
    the bonds from the flyer's last row to the target's first are a contact, linearised at rest:
    a normal spring of k_interface and no shear spring or dashpot. The Bloch phase of a bond is
    exp(i q dy), dy its y offset (a gauge that leaves the eigenvalues alone). C~ includes each
    bond's gamma (so it is used with gamma = 1).
    """
    d = target.d
    n_rows = 2 * rows
    dofs = 3 if rotation else 2
    size = n_rows * dofs
    qs = 2 * math.pi * np.arange(n_q) / (n_q * d)
    kmat = np.zeros((n_q, size, size), complex)
    cmat = np.zeros_like(kmat)
    angles = (math.pi / 2, math.pi / 6, -math.pi / 6)
    for r in range(n_rows):
        for b, angle in enumerate(angles):
            rb = r if b == 0 else r + 1
            if rb >= n_rows:
                continue
            e = np.array([math.cos(angle), math.sin(angle)])
            t = np.array([-e[1], e[0]])
            p = np.exp(1j * qs * d * e[1])
            interface = r == rows - 1 and rb == rows
            spr = flyer if r < rows else target
            gn = np.zeros((n_q, size), complex)
            gs = np.zeros((n_q, size), complex)
            ia, ib = r * dofs, rb * dofs
            gn[:, ia : ia + 2] -= e
            gn[:, ib : ib + 2] += e[None, :] * p[:, None]
            gs[:, ia : ia + 2] -= t
            gs[:, ib : ib + 2] += t[None, :] * p[:, None]
            if rotation:
                gs[:, ia + 2] -= d / 2
                gs[:, ib + 2] -= (d / 2) * p
            nn = np.conj(gn)[:, :, None] * gn[:, None, :]
            if interface:
                kmat += k_interface * nn
                continue
            kmat += spr.k_n * nn
            kmat += spr.k_s * np.conj(gs)[:, :, None] * gs[:, None, :]
            cmat += _gamma(spr, 1.0) * nn  # scaled by the damping ratio at the call
    inv = []
    for r in range(n_rows):
        spr = flyer if r < rows else target
        inv += [1 / spr.mass, 1 / spr.mass, 1 / spr.inertia][:dofs]
    minv = np.sqrt(np.array(inv))
    scale = minv[None, :, None] * minv[None, None, :]
    return kmat * scale, cmat * scale


@lru_cache(maxsize=64)
def flyer_time_step_factor(
    target: Springs,
    flyer: Springs,
    k_interface: float,
    rotation: bool = True,
    damping_ratio: float = 0.0,
    rows: int = 6,
    n_q: int = 32,
) -> tuple[float, str]:
    """Largest C (dt = C d / c_L of the target) for a target struck by a flyer of another
    lattice, and which limit sets it: (C, "target" | "flyer" | "interface").

    The smallest of three: the target's lattice (:func:`max_time_step_factor`), the flyer's
    (its own C_f at dt = C_f d / c_L,f, so C_f c_L / c_L,f here) and a strip of flyer rows on
    target rows joined by the contact (:func:`_strip_matrices`), which holds the modes the
    interface adds. Damped, the strip's limit comes from the spectral radius of the damped
    update, as for the bulk lattice.
    """
    c_t = max_time_step_factor(target, rotation, damping_ratio)
    c_f = max_time_step_factor(flyer, rotation, damping_ratio) * target.c_l / flyer.c_l
    kt, ct = _strip_matrices(target, flyer, k_interface, rotation, rows, n_q)
    to_dt = target.d / target.c_l
    w2 = np.linalg.eigvalsh(kt)
    c_s = 2.0 / (math.sqrt(float(w2.max())) * to_dt)
    if damping_ratio > 0.0:
        c_s = _strip_limit(kt, ct * damping_ratio, to_dt, c_s, min(c_t, c_f))
    limits = {"target": c_t, "flyer": c_f, "interface": c_s}
    which = min(limits, key=lambda k: (limits[k], k != "target"))  # a tie: the target's
    return limits[which], which


def _strip_limit(kt, ct, to_dt: float, undamped: float, bulk: float) -> float:
    """The strip's damped limit where it can set the scene's, else inf.

    Where the strip's update is stable just above ``bulk`` (the smaller of the two lattices'
    limits, by more than the bisection's tolerance), the bisection would end at ``bulk`` or
    above, and the interface does not set the limit: one evaluation instead of a bisection."""
    above = bulk + 2e-6 * undamped
    if above < undamped and _radius(kt, ct, above * to_dt, 1.0) <= 1.0 + 1e-6:
        return math.inf
    return _damped_limit(kt, ct, 1.0, to_dt, undamped)
