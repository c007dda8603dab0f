"""A run's initial state: the bundles the kernels take (``kernels.state``), allocated from a
scene (MODEL.md section 7's state per particle and per bond; the contact candidates of
section 5; the books of the energy ledger).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from lsmstudy.kernels.state import (
    MEASURED,
    N_ACC,
    N_CAND,
    N_COUNTS,
    REBUILD,
    Books,
    Boundary,
    Constants,
    Contacts,
    Particles,
    Slots,
)
from lsmstudy.model.scene import Scene


class Bundles(NamedTuple):
    particles: Particles
    slots: Slots
    contacts: Contacts
    constants: Constants
    boundary: Boundary
    books: Books


def allocate(scene: Scene) -> Bundles:
    """The state at the moment of impact: the lattice at rest but for the drive's velocity, the
    bonds as built, the contact candidates (present particles short of six bonds), the pair
    buffers at a first capacity, the run's constants and zeroed books."""
    lat = scene.lattice
    sp = scene.springs
    n = lat.n_particles
    z = np.zeros
    particles = Particles(
        lat.x.copy(),
        lat.y.copy(),
        z(n),
        scene.velocity0[:, 0].copy(),
        scene.velocity0[:, 1].copy(),
        z(n),
        z(n),
        z(n),
        z(n),
        scene.inv_mass,
    )
    state = scene.bond_state.copy()
    slots = Slots(
        int(lat.row_start),
        int(lat.n_rows),
        int(lat.n_cols),
        scene.chunk_rows,
        lat.bond_j,
        lat.bond_image,
        state,
        scene.bond_energy_limit,
        np.full(state.size, -1, np.int64),
        np.zeros(state.size),
    )
    # candidates for contact: present particles short of a full set of six bonds
    is_cand = scene.present & (scene.coordination < 6)
    cand = z(n, np.int64)
    first = np.flatnonzero(is_cand)
    cand[: first.size] = first
    counts = z(N_COUNTS, np.int64)
    counts[N_CAND] = first.size
    counts[REBUILD] = 1
    counts[MEASURED] = -1
    cap = 4 * first.size + 64
    contacts = Contacts(
        is_cand,
        cand,
        lat.x.copy(),
        lat.y.copy(),
        z(cap, np.int64),
        z(cap, np.int64),
        z(cap),
        counts,
        z(lat.n_rows + 3, np.int64),
        z(lat.n_rows + 2),
        z(lat.n_rows + 3),
        z(0, np.int64),
        z(0, np.int64),
    )
    constants = Constants(
        dt=float(scene.dt),
        k_n=float(sp.k_n),
        k_s=float(sp.k_s),
        l0=float(sp.d),
        mass=float(sp.mass),
        inertia=float(sp.inertia),
        y_period=float(lat.width),
        gamma=float(scene.gamma),
        mu=float(scene.material.friction_coefficient),
        v_eps=float(scene.friction_velocity),
        skin=float(scene.contact_skin),
        rear_impedance=float(scene.rear_impedance),
        piston_velocity=float(scene.piston_velocity),
        flyer_end=int(scene.flyer_end),
        flyer_k_n=float(scene.flyer_springs.k_n),
        flyer_k_s=float(scene.flyer_springs.k_s),
        flyer_mass=float(scene.flyer_springs.mass),
        flyer_inertia=float(scene.flyer_springs.inertia),
        flyer_gamma=float(scene.flyer_gamma),
        interface_k_n=float(scene.interface_stiffness),
        tension_weight=float(scene.tension_weight),
    )
    boundary = Boundary(
        np.asarray(scene.piston_idx, np.int64), np.asarray(scene.rear_idx, np.int64)
    )
    n_chunks = scene.chunk_rows.size - 1
    damped = scene.gamma > 0.0  # the bond dashpots' books (kernels.state.Books)
    books = Books(
        z(N_ACC),
        z(n_chunks),
        z(n_chunks, np.int64),
        z((n_chunks, 2)),
        z(int(lat.n_rows)),
        z(3 * n if damped else 0),
        z(n_chunks if damped else 0),
    )
    return Bundles(particles, slots, contacts, constants, boundary, books)
