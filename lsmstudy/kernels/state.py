"""The named bundles of arrays that cross the kernel boundary, and the energy ledger.

Every compiled entry point takes these bundles (numba passes a namedtuple of arrays as a struct
and unpacks it for free) and unpacks them at its top; the compile-time switches (rotation,
fracture, contacts) stay separate arguments. Shapes: ``n`` particles, ``3n`` bond slots (see
``lsmstudy.model.lattice``), ``cap`` the capacity of the contact-pair buffers.

The energy ledger is declared once, here (this package imports nothing above it): its order is
the order in which the books are summed, and the booked terms' order gives the indices of the
accumulator ``Books.acc``. ``lsmstudy.run.dataset`` takes the variables' metadata from it, the
recorder its columns and the energy total, and the tests their budgets.
"""

from collections import namedtuple

#: x, y, theta, v_x, v_y, omega, f_x, f_y, tau [n] float64 (m, rad, m/s, rad/s, N/m, N); the
#: inverse mass [n] (1/kg; 0 for a piston row or an absent site). Per unit thickness.
Particles = namedtuple(
    "Particles", ["x", "y", "theta", "vx", "vy", "omega", "fx", "fy", "tau", "inv_mass"]
)

#: The bond slots and the rows the bond kernel walks: ``row_start`` (lattice row of row 0),
#: ``n_rows``, ``n_cols``; ``chunk_rows`` [n_chunks + 1] int64 (row bounds of the parallel
#: chunks); ``bond_j`` [3n] int32 (far end), ``bond_image`` [3n] int8 (its y period);
#: ``state`` [3n] uint8 (1 intact, 0 broken or absent, 2 broken in this step); ``e_break``
#: [3n] float64 (E_b = E_s*, J/m; infinite where nothing can break); the record of each bond that
#: breaks in a run: ``break_step`` [3n] int64 (the step it broke in, t = step dt after impact;
#: -1: it has not broken) and ``break_tension`` [3n] float64 (the tensile share of the energy
#: that broke it, w E_n / (w E_n + E_s) with E_n = 1/2 k_n max(dn, 0)^2, E_s = 1/2 k_s ds^2
#: and w the criterion's tension weight (Constants): 0 a pure shear failure, 1 a pure tensile
#: one; see ``integrate.process_breaks``).
Slots = namedtuple(
    "Slots",
    ["row_start", "n_rows", "n_cols", "chunk_rows", "bond_j", "bond_image", "state", "e_break",
     "break_step", "break_tension"],
)  # fmt: skip

#: Contact candidates and the fixed-capacity pair buffers: ``is_cand`` [n] bool, ``cand`` [n]
#: int64 (the first counts[N_CAND] are the candidates), ``ref_x``, ``ref_y`` [n] (positions at
#: the last rebuild, for the skin test), ``pair_i``, ``pair_j`` [cap] int64, ``pair_ft`` [cap]
#: (tangential force of each pair at the last force evaluation), ``counts`` [N_COUNTS] int64,
#: ``strip_start`` [m + 1] int64 and ``strip_part`` [m] float64 (m at least the most strips a
#: rebuild makes): the pair list is strip by strip, pairs[strip_start[s]:strip_start[s + 1]]
#: those of strip s (``kernels.contacts``), then the pairs added since the rebuild;
#: ``strip_min`` [m + 1] the smallest squared pair distance per strip (the last: the added
#: pairs) at the last force evaluation; ``room_i``, ``room_j`` int64, the rebuild's scratch
#: (grown on request, counts[ROOM], and kept: no fresh memory to fault in at every rebuild).
Contacts = namedtuple(
    "Contacts",
    [
        "is_cand",
        "cand",
        "ref_x",
        "ref_y",
        "pair_i",
        "pair_j",
        "pair_ft",
        "counts",
        "strip_start",
        "strip_part",
        "strip_min",
        "room_i",
        "room_j",
    ],
)

#: Scalars of the run, all float64: time step dt (s), spring constants k_n, k_s (N/m per m),
#: rest length l0 = d (m), particle mass and moment of inertia (per m), the y period
#: ``y_period`` (m: the periodic strip's n_cols d, not the sample's width key), the
#: bond dashpot gamma, friction coefficient mu and regularisation v_eps (m/s), contact skin
#: (m), the rear dashpot's impedance per particle (rho c_L d) and the piston velocity (m/s).
#: A flyer of another material: particles [0, flyer_end) (int; 0: none, the flyer is of the
#: target's material) have the flyer's springs, mass, moment of inertia and dashpot; a contact
#: between one of them and a target particle has the normal stiffness interface_k_n (where
#: flyer_end is 0 these equal the target's, and nothing reads them). ``tension_weight`` is
#: E_s* / E_n*, the weight of a bond's tensile energy in the failure criterion (1: one energy).
Constants = namedtuple(
    "Constants",
    [
        "dt",
        "k_n",
        "k_s",
        "l0",
        "mass",
        "inertia",
        "y_period",
        "gamma",
        "mu",
        "v_eps",
        "skin",
        "rear_impedance",
        "piston_velocity",
        "flyer_end",
        "flyer_k_n",
        "flyer_k_s",
        "flyer_mass",
        "flyer_inertia",
        "flyer_gamma",
        "interface_k_n",
        "tension_weight",
    ],
)

#: Particles that a boundary acts on: the piston row and the rear row (int64 indices).
Boundary = namedtuple("Boundary", ["piston_idx", "rear_idx"])

#: What the loop books: ``acc`` [N_ACC] (the ledger's booked terms, then the registers below),
#: ``chunk_fracture`` [n_chunks] and ``chunk_breaks`` [n_chunks] int64 (per-chunk fracture
#: energy and break count of the present step, summed in chunk order for determinism),
#: ``chunk_sums`` [n_chunks, 2] (per chunk, the intact bonds' strain energy and smallest
#: squared length, from a force pass asked to measure them: see counts[MEASURED]) and
#: ``row_virial`` [n_rows] (from the same pass: per lattice row, half of r_x F_x of each slot
#: with an end in the row); with bond dashpots, ``slot_damping`` [3n] (each slot's dashpot
#: g = gamma (dv . r) / |r|^2 at the last bond pass, 0 where none) and ``chunk_damping``
#: [n_chunks] (the dissipation that pass found to book, per chunk, over h = dt / 2; see
#: ``kernels.bonds.accumulate_bond_forces``); without, both may be empty.
Books = namedtuple(
    "Books",
    ["acc", "chunk_fracture", "chunk_breaks", "chunk_sums", "row_virial", "slot_damping",
     "chunk_damping"],
)  # fmt: skip

#: The probes' slabs as an output sample reads them, CSR lists per probe: ``members`` int64 and
#: ``member_start`` [n_probes + 1] (its particles); ``slots`` int64, ``weights`` float64 and
#: ``slot_start`` [n_probes + 1] (its bond slots and their weights, 1/2 per end in the slab);
#: ``rows`` int64 and ``row_start`` [n_probes + 1] (its lattice rows where its particles are
#: whole rows, else empty with row_start[-1] = 0); ``slab`` [n] int64 (each particle's probe,
#: -1: none); ``per_member`` [n_probes] (1 / (area x members), the stress's normalisation).
Probes = namedtuple(
    "Probes",
    ["members", "member_start", "slots", "weights", "slot_start", "rows", "row_start", "slab",
     "per_member"],
)  # fmt: skip

# -- the energy ledger --------------------------------------------------------------------
#: (name, kind, long name). kind "state": computed from the state when sampled; "booked":
#: accumulated by the loop as it leaves the particles; "input": work done on the system,
#: booked likewise. The total is the sum of the "state" and "booked" terms in this order; the
#: budget closes when total - initial total = the "input" terms.
LEDGER = (
    ("kinetic_energy", "state", "kinetic energy, translation and rotation"),
    ("strain_energy", "state", "strain energy of bonds and contacts"),
    ("fracture_energy", "booked", "energy released by broken bonds"),
    ("friction_energy", "booked", "energy dissipated by contact friction"),
    ("damping_energy", "booked", "energy dissipated by bond dashpots"),
    ("absorbed_energy", "booked", "energy absorbed by the rear dashpot"),
    ("drive_work", "input", "work done on the sample by the piston"),
)
BOOKED = tuple(name for name, kind, _ in LEDGER if kind != "state")
N_BOOKED = len(BOOKED)
BOOKED_IS_INPUT = tuple(kind == "input" for _, kind, _ in LEDGER if kind != "state")
ACC_FRACTURE = BOOKED.index("fracture_energy")
ACC_FRICTION = BOOKED.index("friction_energy")
ACC_DAMPING = BOOKED.index("damping_energy")
ACC_ABSORBED = BOOKED.index("absorbed_energy")
ACC_PISTON = BOOKED.index("drive_work")
# registers after the booked terms: bonds broken so far, the contacts' strain energy at the
# last force evaluation, the external force on the piston at the last step (trapezoid rule),
# a register that stays zero, and the "pending" halves of the dashpots' work (the bond
# dashpots' stays zero since issue 18: the bond pass books their work as it is done, the second
# half-kick's part of each force at the next pass, see kernels.bonds.accumulate_bond_forces).
#
# A force F_n of velocity Verlet acts in two half-kicks, the second of step n and the first of
# step n + 1, and does the work dt F_n . v_n in all. The loop books that whole work when F_n is
# evaluated, and keeps in a pending register the part of it that the next half-kick has yet to
# do, h F_n . (v_n + v_{n+1/2}) / 2 with v_{n+1/2} = v_n + h F_n / m (known then). A term's
# value at a sample is its booked work minus its pending part, which is exactly the work done
# up to that moment: the budget then closes to the scheme's own second-order error, where
# booking the whole work left a first-order error at both ends of a run.
ACC_BREAKS = len(BOOKED)
ACC_CONTACT = ACC_BREAKS + 1
ACC_PISTON_FORCE = ACC_BREAKS + 2
ACC_NONE = ACC_BREAKS + 3
ACC_DAMPING_PENDING = ACC_BREAKS + 4
ACC_ABSORBED_PENDING = ACC_BREAKS + 5
N_ACC = ACC_BREAKS + 6
#: the pending register of each booked term (ACC_NONE: none)
BOOKED_PENDING = tuple(
    {"damping_energy": ACC_DAMPING_PENDING, "absorbed_energy": ACC_ABSORBED_PENDING}.get(
        name, ACC_NONE
    )
    for name in BOOKED
)


def booked_value(acc, q: int) -> float:
    """The work booked term q has done so far: booked, less what the next half-kick has yet to
    do (its pending register; see above). Plain Python here, compiled by the kernels."""
    return acc[q] - acc[BOOKED_PENDING[q]]


def booked_values(acc) -> dict:
    """{name: booked_value} of every booked term of the ledger, in its order."""
    return {name: float(booked_value(acc, q)) for q, name in enumerate(BOOKED)}


def ledger_error(total: float, work: float, guard) -> float:
    """|total - initial - input| / max(initial + input): the ledger's error, with
    guard[GUARD_E0] the initial total; the running scale guard[GUARD_SCALE] is updated.
    Plain Python here (the Python samples call it), compiled by the kernels."""
    e0 = guard[GUARD_E0]
    scale = max(guard[GUARD_SCALE], e0 + work, 1e-300)
    guard[GUARD_SCALE] = scale
    return abs(total - e0 - work) / scale


# -- the counters of Contacts.counts ------------------------------------------------------
N_CAND = 0  # candidates in use
N_PAIRS = 1  # pairs in the list
N_REBUILDS = 2  # pair-list rebuilds so far
REBUILD = 3  # 1: rebuild the list at the next step (a fresh state)
STAGE = 4  # where an interrupted step resumes (the STAGE_ values below)
NEEDED = 5  # > 0: the loop stopped because the pair buffers need this capacity
GUARD_STOP = 6  # 1: the loop stopped because the energy guard failed
N_STEPS = 7  # steps completed since the start of the run
N_STRIPS = 8  # strips of the pair list at the last rebuild
N_MAIN = 9  # pairs in the strip-ordered part of the list (the rest were added since)
MEASURED = 10  # the step (counts[N_STEPS]) whose force pass filled Books.chunk_sums; -1: none
ROOM = 11  # > 0: a rebuild stopped because its scratch (room_i, room_j) needs this size
N_COUNTS = 12

# -- the energy guard's array (float64) ---------------------------------------------------
GUARD_E0 = 0  # the initial total of the ledger
GUARD_SCALE = 1  # max(initial total + input so far), the error's denominator
GUARD_TOLERANCE = 2  # the largest error accepted
GUARD_ERROR = 3  # the error at the last check
GUARD_MAX = 4  # the largest error the checks inside the loop have seen
N_GUARD = 5

# the stages of one step at which an overflow can stop it and from which it resumes
STAGE_START = 0  # before the first half-kick and drift
STAGE_PAIRS = 1  # after the drift: the pair list is (re)built if asked
STAGE_BONDS = 2  # bond forces and fracture
STAGE_BREAKS = 3  # newly broken bonds handed to the pair list, then the rest of the step
