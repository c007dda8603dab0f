"""Diagnostics of MODEL.md section 8, computed from the state of a running simulation.

Sign convention: ``probe_stress`` is the virial sigma_xx with compression positive, the usual
convention of shock physics: sigma_i = -(1/A) sum_j 1/2 r_ij (x) F_ij with r_ij = x_j - x_i and
F_ij the force on i from j, A = (sqrt(3)/2) d^2. Under a plane elastic shock it equals
rho c_L u_p.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lattice import ROW_SPACING


@dataclass
class Probes:
    """Slabs of width 2d around n evenly spaced planes: depth [n] (m), per-particle slab id."""

    depth: np.ndarray
    slab: np.ndarray  # [n_particles] int32, -1 outside every slab
    members: list  # particle indices per slab
    bonds: list  # bond indices touching each slab
    weights: list  # 1/2 per end inside the slab
    area: float


def make_probes(scene, n_probes: int) -> Probes:
    lat = scene.lattice
    d = lat.d
    depth = scene.length * np.arange(1, n_probes + 1) / (n_probes + 1)
    slab = np.full(lat.n_particles, -1, np.int32)
    members, bonds, weights = [], [], []
    for q, xq in enumerate(depth):
        inside = scene.is_target & (np.abs(lat.x - xq) <= d * (1 + 1e-9))
        slab[inside] = q
        members.append(np.flatnonzero(inside))
        w = 0.5 * inside[lat.bond_i] + 0.5 * inside[lat.bond_j]
        sel = np.flatnonzero(w > 0)
        bonds.append(sel.astype(np.int64))
        weights.append(w[sel])
    return Probes(depth, slab, members, bonds, weights, ROW_SPACING * d * d)


def free_surface_velocity(vx: np.ndarray, rear_idx: np.ndarray) -> float:
    """Mean x-velocity of the rear row (what a VISAR would see)."""
    return float(vx[rear_idx].mean())


def probe_velocity(vx: np.ndarray, probes: Probes) -> np.ndarray:
    return np.array([vx[m].mean() for m in probes.members])


def pullback(time: np.ndarray, fsv: np.ndarray, rho_cl: float) -> tuple[float, float]:
    """(pullback_velocity du, spall_strength rho c_L du / 2) from a free-surface record.

    du is the drop from the first peak to the minimum that follows it, where the record rises
    again after that minimum (a true pullback); NaN otherwise.
    """
    if fsv.size < 5 or not np.all(np.isfinite(fsv)):
        return float("nan"), float("nan")
    peak = float(np.max(fsv))
    if peak <= 0:
        return float("nan"), float("nan")
    # first peak: first sample within 2 % of the maximum of the first rise
    i_peak = int(np.argmax(fsv >= 0.98 * peak))
    while i_peak + 1 < fsv.size and fsv[i_peak + 1] >= fsv[i_peak]:
        i_peak += 1
    rest = fsv[i_peak:]
    i_min = int(np.argmin(rest))
    if i_min == 0 or i_min == rest.size - 1 or rest[i_min:].max() <= rest[i_min] + 0.02 * peak:
        return float("nan"), float("nan")
    du = float(fsv[i_peak] - rest[i_min])
    return du, rho_cl * du / 2.0
