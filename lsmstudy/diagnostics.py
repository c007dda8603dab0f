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
from .microstructure import polygon_areas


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


# -- damage, voids and shielding at the end of a run (MODEL.md section 8) ------------------
def slab_edges(n_rows: int, bin_rows: int, h: float, length: float) -> np.ndarray:
    """Slab edges (m), falling between rows: slab s holds rows s*B .. (s+1)*B - 1."""
    n_slabs = -(-n_rows // bin_rows)
    edges = (np.arange(n_slabs + 1) * bin_rows - 0.5) * h
    return np.clip(edges, 0.0, length)


def bonds_per_row(mask: np.ndarray, n_rows: int, n_cols: int) -> np.ndarray:
    """Count of a per-slot mask [3n] by the row of each slot's near end [n_rows].

    Slots are b = k n + p with particles row-major, so the mask is a [3, rows, cols] block.
    """
    return mask.reshape(3, n_rows, n_cols).sum(axis=(0, 2))


def damage_profile(initial_per_row, broken_per_row, bin_rows):
    """Broken / initial target bonds per slab of ``bin_rows`` rows (NaN in an empty slab).

    A bond belongs to the slab of its near end's row: every slab of a uniform lattice then holds
    the same bonds (B rows of in-row bonds and B layers of inter-row bonds), so the profile does
    not alias.
    """
    n_rows = initial_per_row.size
    n_slabs = -(-n_rows // bin_rows)
    slab = np.arange(n_rows) // bin_rows
    total = np.bincount(slab, weights=initial_per_row, minlength=n_slabs)
    gone = np.bincount(slab, weights=broken_per_row, minlength=n_slabs)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, gone / np.maximum(total, 1), np.nan)


def contiguous_depths(profile, edges, severe):
    """(damaged_depth, shielded_depth) of a damage profile, m.

    damaged: the run of slabs from the impact face with damage >= severe; shielded: the run
    of slabs ending at the rear face with damage < severe. Empty slabs (NaN) end both runs.
    """
    n = profile.size
    k = 0
    while k < n and profile[k] >= severe:
        k += 1
    damaged = float(edges[k] - edges[0])
    m = n
    while m > 0 and profile[m - 1] < severe:
        m -= 1
    shielded = float(edges[-1] - edges[m])
    return damaged, shielded


def particle_damage(n, bond_i, bond_j, target_bond, broken):
    """Broken / initial target bonds of each particle [n] (NaN where it had none)."""
    initial = np.bincount(bond_i[target_bond], minlength=n) + np.bincount(
        bond_j[target_bond], minlength=n
    )
    b = target_bond & broken
    gone = np.bincount(bond_i[b], minlength=n) + np.bincount(bond_j[b], minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(initial > 0, gone / np.maximum(initial, 1), np.nan)


def void_collapse_profile(void_depth, collapsed, edges):
    """Collapsed fraction of the voids whose centre lies in each slab (NaN with none)."""
    n_slabs = edges.size - 1
    slab = np.clip(np.searchsorted(edges, void_depth, side="right") - 1, 0, n_slabs - 1)
    total = np.bincount(slab, minlength=n_slabs)
    hit = np.bincount(slab, weights=collapsed.astype(float), minlength=n_slabs)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, hit / np.maximum(total, 1), np.nan)


def end_state(sim, data: dict, coords: dict) -> None:
    """Damage profile, shielding, void collapse and the damage map of a Simulation's state."""
    sc = sim.scene
    lat = sc.lattice
    h = ROW_SPACING * lat.d
    first = -lat.row_start * lat.n_cols  # lattice index of target site 0
    broken = sim.state != 1
    edges = slab_edges(sc.n_target_rows, sc.bin_rows, h, sc.length)
    # per row of the whole lattice (flyer rows first), then the target's rows alone
    initial = bonds_per_row(sim.target_bond, lat.n_rows, lat.n_cols)
    gone = bonds_per_row(sim.target_bond & broken, lat.n_rows, lat.n_cols)
    first_row = -lat.row_start
    profile = damage_profile(initial[first_row:], gone[first_row:], sc.bin_rows)
    coords["depth"] = 0.5 * (edges[:-1] + edges[1:])
    data["damage_profile"] = profile
    damaged, shielded = contiguous_depths(profile, edges, sc.severe_damage)
    data["damaged_depth"] = damaged
    data["shielded_depth"] = shielded
    pd = particle_damage(lat.n_particles, lat.bond_i, lat.bond_j, sim.target_bond, broken)
    keep = np.flatnonzero(sc.is_target)
    data["particle_depth"] = lat.x[keep].astype(np.float32)
    data["particle_y"] = lat.y[keep].astype(np.float32)
    data["particle_damage"] = pd[keep].astype(np.float32)
    micro = sc.microstructure
    voids = micro.voids if micro is not None else None
    data["measured_porosity"] = voids.porosity if voids is not None else 0.0
    n_voids = voids.n_voids if voids is not None else 0
    data["n_voids"] = n_voids
    if n_voids:
        rim = voids.rim + first
        a0 = polygon_areas(lat.x, lat.y, rim, voids.rim_start, lat.width)
        a = polygon_areas(sim.x, sim.y, rim, voids.rim_start, lat.width)
        ratio = a / a0
        collapsed = ratio < sc.collapse_ratio
        coords["void"] = np.arange(n_voids)
        data["void_area_ratio"] = ratio
        data["void_depth"] = voids.centre_x
        data["void_size"] = voids.diameter
        data["void_collapse_profile"] = void_collapse_profile(voids.centre_x, collapsed, edges)
        data["collapsed_void_fraction"] = float(np.mean(collapsed))
    else:
        data["void_collapse_profile"] = np.full(profile.size, np.nan)
        data["collapsed_void_fraction"] = float("nan")
