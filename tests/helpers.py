"""Helpers and constants shared by the tests: small scenes and direct access to the kernels.

Tests import these with ``from helpers import ...`` (``tests`` is on pytest's ``pythonpath``);
conftest.py holds only fixtures.
"""

from __future__ import annotations

import numpy as np

from lsmstudy.kernels.jit import call_literal
from lsmstudy.kernels.state import N_ACC, Books, Constants, Particles, Slots
from lsmstudy.model.case import resolve_case
from lsmstudy.model.materials import PRESETS, springs
from lsmstudy.model.scene import Setup, assemble_scene
from lsmstudy.run.simulation import LITERAL, Simulation

ALUMINA = PRESETS["alumina"]
D = 10e-6  # particle diameter of the test lattices [m]
ALUMINA_SPRINGS = springs(ALUMINA, D)
# attributes of a run that measure the machine, not the physics: they differ between two runs
TIMING = {"wall_time", "loop_time", "compile_time", "particle_steps_per_second"}


def bond_kernel(
    lat, x, y, th, spr, rotation=True, state=None, e_break=None, damped=None, weight=1.0
):
    """One call of the numba bond kernel: (fx, fy, tau, state after, fracture energy booked).

    With ``e_break`` (a number or one per slot) fracture is on; without, it is off. With
    ``damped`` = (velocities [n, 2], gamma, flyer_end, flyer_gamma) the bond dashpots act too
    (the particles [0, flyer_end) with flyer_gamma), and the result ends with each slot's
    dashpot g = gamma (dv . r) / |r|^2, Books.slot_damping [3n]. ``weight`` is the criterion's
    tension weight E_s* / E_n* (e_break then is E_s*).
    """
    from lsmstudy.kernels.bonds import accumulate_bond_forces
    from lsmstudy.model.lattice import row_chunks

    n = x.size
    fx, fy, tq = np.zeros(n), np.zeros(n), np.zeros(n)
    chunks = row_chunks(lat.n_rows)
    state = lat.bond_exists.astype(np.uint8) if state is None else state.copy()
    fracture = e_break is not None
    limit = np.full(lat.n_slots, np.inf) if not fracture else np.asarray(e_break, float)
    frac = np.zeros(chunks.size - 1)
    n_chunks = chunks.size - 1
    par = particles(x, y, th, fx, fy, tq)
    con = constants(spr, lat.width)._replace(tension_weight=float(weight))
    if damped is not None:
        vel, gamma, flyer_end, flyer_gamma = damped
        par = par._replace(vx=np.array(vel[:, 0]), vy=np.array(vel[:, 1]))
        con = con._replace(gamma=float(gamma), flyer_end=int(flyer_end),
                           flyer_gamma=float(flyer_gamma))  # fmt: skip
    sd = np.zeros(lat.n_slots)
    # compiled for its (rotation, damping), as a run compiles it (kernels.jit.call_literal)
    call_literal(
        accumulate_bond_forces,
        LITERAL,
        slots=slots(lat, state, limit),
        particles=par,
        consts=con,
        books=Books(
            np.zeros(N_ACC),
            frac,
            np.zeros(n_chunks, np.int64),
            np.zeros((n_chunks, 2)),
            np.zeros(lat.n_rows),
            sd,
            np.zeros(n_chunks),
        ),
        rotation=bool(rotation),
        fracture=fracture,
        energy=False,
        damping=con.gamma > 0.0,
    )
    if damped is not None:
        return fx, fy, tq, state, float(frac.sum()), sd
    return fx, fy, tq, state, float(frac.sum())


def slots(lat, state, e_break=None):
    """The kernels' Slots bundle of a lattice (nothing breaks without ``e_break``)."""
    from lsmstudy.model.lattice import row_chunks

    limit = np.inf if e_break is None else e_break
    return Slots(
        lat.row_start,
        lat.n_rows,
        lat.n_cols,
        row_chunks(lat.n_rows),
        lat.bond_j,
        lat.bond_image,
        state,
        np.broadcast_to(np.asarray(limit, float), (lat.n_slots,)).copy(),
        np.full(lat.n_slots, -1, np.int64),
        np.zeros(lat.n_slots),
    )


def particles(x, y, th, fx=None, fy=None, tq=None):
    """The kernels' Particles bundle: at rest, unit inverse mass, forces zero unless given."""
    n = x.size
    z = np.zeros
    fx, fy, tq = (z(n) if f is None else f for f in (fx, fy, tq))
    return Particles(x, y, th, z(n), z(n), z(n), fx, fy, tq, np.ones(n))


def constants(spr, width, gamma=0.0):
    """The kernels' Constants bundle for springs ``spr`` (dt and the contact scalars unused)."""
    return Constants(
        dt=1.0,
        k_n=spr.k_n,
        k_s=spr.k_s,
        l0=spr.d,
        mass=spr.mass,
        inertia=spr.inertia,
        y_period=float(width),
        gamma=float(gamma),
        mu=0.0,
        v_eps=1.0,
        skin=0.0,
        rear_impedance=0.0,
        piston_velocity=0.0,
        flyer_end=0,
        flyer_k_n=spr.k_n,
        flyer_k_s=spr.k_s,
        flyer_mass=spr.mass,
        flyer_inertia=spr.inertia,
        flyer_gamma=float(gamma),
        interface_k_n=spr.k_n,
        tension_weight=1.0,
    )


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
    inv_mass=None,
    **overrides,
):
    """A Simulation of an arbitrary lattice and initial velocity [n, 2].

    Every particle has the springs' mass unless ``inv_mass`` says otherwise (0: a piston row).

    ``overrides`` replace the built scene's resolved fields (``dt=...``): how a test bypasses a
    guard on purpose."""
    case = dict(case or {})
    num = dict(case.get("numerics", {}))
    num.setdefault("rotation", rotation)
    num.setdefault("contacts", contacts)
    # auto: dt is exactly C d / c_L (an explicit end time would shorten it to land on the end)
    num.setdefault("end_time", "auto")
    case["numerics"] = num
    case.setdefault("fracture", {"criterion": "none"})
    case.setdefault("material", {"preset": "alumina", "friction_coefficient": 0.0})
    case.setdefault("drive", {"kind": "piston", "velocity": 1.0})
    case.setdefault("sample", {"length": 1e-3, "width": 1e-3, "particle_diameter": lat.d})
    rc = resolve_case(case)
    from lsmstudy.model.materials import resolve_material

    mat = resolve_material(
        {k: v for k, v in rc["material"].items() if v is not None and k != "plane"}
    )
    spr = springs(mat, lat.d)
    n = lat.n_particles
    state = lat.bond_exists.astype(np.uint8) if bond_state is None else bond_state
    setup = Setup(
        lat,
        np.asarray(velocity, float),
        np.full(n, 1.0 / spr.mass) if inv_mass is None else np.asarray(inv_mass, float),
        np.ones(n, bool),
        np.zeros(0, np.int64) if rear_idx is None else rear_idx,
        np.zeros(0, np.int64) if piston_idx is None else piston_idx,
        lat.n_rows,
        float(lat.x.max() - lat.x.min()),
        0.0,
    )
    scene = assemble_scene(rc, state, mat, spr, setup, **overrides)
    return Simulation(scene)


#: the tiny cases of benchmarks/study.py --many: an auto end (settled), contacts, fracture
TINY = {
    "sample": {"length": 0.3e-3, "width": 0.1e-3, "particle_diameter": 10e-6},
    "drive": {"kind": "flyer", "thickness": 0.1e-3, "velocity": 400.0},
    "voids": {"porosity": 0.1, "diameter": 30e-6},
    "outputs": {"n_probes": 1},
    "seed": 5,
}


#: a porous case crushed by its flyer (91 % of bonds broken): the pair buffers grow inside the
#: loop, friction and rotation act, three probes (tests/test_parallel.py, test_compiled_samples)
CRUSHED = {
    "sample": {"length": 0.4e-3, "width": 0.12e-3, "particle_diameter": 10e-6},
    "drive": {"kind": "flyer", "thickness": 0.1e-3, "velocity": 700.0},
    "voids": {"porosity": 0.15, "diameter": 30e-6},
    "material": {"friction_coefficient": 0.3},
    "numerics": {"end_time": 60e-9, "rotation": True},
    "outputs": {"n_probes": 3},
    "seed": 3,
}


def energy_growth(sim, checks: int, every: int = 50) -> float:
    """How much the energy of an edited (thermalised) state grows: ``checks`` times ``every``
    steps from its forces, the largest total of the second half over the first's (inf once it
    is not finite). Near a stability limit Verlet's energy swings widely but stays bounded;
    beyond it, it grows."""
    sim.recompute_forces()
    energy = []
    for _ in range(checks):
        sim.advance(every)
        energy.append(sim.kinetic_energy() + sim.strain_energy())
    half = checks // 2
    late = max(energy[half:])
    return late / max(energy[:half]) if np.isfinite(late) else np.inf
