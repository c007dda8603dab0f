"""Helpers and constants shared by the tests: small scenes and direct access to the kernels.

Tests import these with ``from helpers import ...`` (``tests`` is on pytest's ``pythonpath``);
conftest.py holds only fixtures.
"""

from __future__ import annotations

import numpy as np

from lsmstudy.case import resolve_case
from lsmstudy.materials import PRESETS, springs
from lsmstudy.scene import assemble_scene
from lsmstudy.simulation import Simulation

ALUMINA = PRESETS["alumina"]
D = 10e-6  # particle diameter of the test lattices [m]
ALUMINA_SPRINGS = springs(ALUMINA, D)
# attributes of a run that measure the machine, not the physics: they differ between two runs
TIMING = {"wall_time", "loop_time", "compile_time", "particle_steps_per_second"}


def bond_kernel(lat, x, y, th, spr, rotation=True, state=None, e_break=None):
    """One call of the numba bond kernel: (fx, fy, tau, state after, fracture energy booked).

    With ``e_break`` (a number or one per slot) fracture is on; without, it is off.
    """
    from lsmstudy.kernels.bonds import accumulate_bond_forces
    from lsmstudy.lattice import row_chunks

    n = x.size
    fx, fy, tq = np.zeros(n), np.zeros(n), np.zeros(n)
    chunks = row_chunks(lat.n_rows)
    state = lat.bond_exists.astype(np.uint8) if state is None else state.copy()
    fracture = e_break is not None
    limit = np.full(lat.n_slots, np.inf) if not fracture else np.asarray(e_break, float)
    frac = np.zeros(chunks.size - 1)
    accumulate_bond_forces(
        lat.row_start,
        lat.n_rows,
        lat.n_cols,
        chunks,
        lat.bond_j,
        lat.bond_image,
        state,
        np.broadcast_to(limit, (lat.n_slots,)).copy(),
        x,
        y,
        th,
        np.zeros(n),
        np.zeros(n),
        fx,
        fy,
        tq,
        spr.k_n,
        spr.k_s,
        spr.d,
        lat.width,
        0.0,
        rotation,
        fracture,
        frac,
        np.zeros(chunks.size - 1, np.int64),
    )
    return fx, fy, tq, state, float(frac.sum())


def kernel_forces(lat, x, y, th, spr, rotation=True, state=None):
    """Bond forces and torques from the numba kernel (fracture off)."""
    return bond_kernel(lat, x, y, th, spr, rotation, state)[:3]


def custom_simulation(
    lat,
    velocity,
    case=None,
    rotation=True,
    contacts=False,
    piston_idx=None,
    rear_idx=None,
    bond_state=None,
):
    """A Simulation of an arbitrary lattice and initial velocity [n, 2]."""
    case = dict(case or {})
    num = dict(case.get("numerics", {}))
    num.setdefault("rotation", rotation)
    num.setdefault("contacts", contacts)
    num.setdefault("end_time", 1e-9)
    case["numerics"] = num
    case.setdefault("fracture", {"criterion": "none"})
    case.setdefault("material", {"preset": "alumina", "friction_coefficient": 0.0})
    case.setdefault("drive", {"kind": "piston", "velocity": 1.0})
    case.setdefault("sample", {"length": 1e-3, "width": 1e-3, "particle_diameter": lat.d})
    rc = resolve_case(case)
    from lsmstudy.materials import resolve_material

    mat = resolve_material(
        {k: v for k, v in rc["material"].items() if v is not None and k != "plane"}
    )
    spr = springs(mat, lat.d)
    n = lat.n_particles
    state = lat.bond_exists.astype(np.uint8) if bond_state is None else bond_state
    scene = assemble_scene(
        rc,
        state,
        mat,
        spr,
        lat,
        np.asarray(velocity, float),
        np.full(n, 1.0 / spr.mass),
        np.ones(n, bool),
        np.zeros(0, np.int64) if rear_idx is None else rear_idx,
        np.zeros(0, np.int64) if piston_idx is None else piston_idx,
        lat.n_rows,
        float(lat.x.max() - lat.x.min()),
        0.0,
    )
    return Simulation(scene)
