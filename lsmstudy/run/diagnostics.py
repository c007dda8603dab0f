"""Diagnostics of MODEL.md section 8, computed from the state of a running simulation.

Sign convention: ``probe_stress`` is the virial sigma_xx with compression positive, the usual
convention of shock physics: sigma_i = -(1/A) sum_j 1/2 r_ij (x) F_ij with r_ij = x_j - x_i and
F_ij the force on i from j, A = (sqrt(3)/2) d^2. Under a plane elastic shock it equals
rho c_L u_p.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lsmstudy.model.lattice import ROW_SPACING
from lsmstudy.model.microstructure import polygon_areas


@dataclass
class ProbeSlabs:
    """Slabs of width 2d around n evenly spaced planes: depth [n] (m), per-particle slab id."""

    depth: np.ndarray
    slab: np.ndarray  # [n_particles] int32, -1 outside every slab
    members: list  # particle indices per slab
    bonds: list  # bond indices touching each slab
    weights: list  # 1/2 per end inside the slab
    area: float


def make_probes(scene, n_probes: int) -> ProbeSlabs:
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
    return ProbeSlabs(depth, slab, members, bonds, weights, ROW_SPACING * d * d)


# -- spall (MODEL.md section 8) -----------------------------------------------------------
def pullback(
    time: np.ndarray,
    fsv: np.ndarray,
    rho_cl: float,
    plateau_duration: float,
    spall_plane: bool,
    dense_until: float = math.inf,
) -> tuple[float, float, str]:
    """(pullback_velocity du, spall_strength rho c_L du / 2, why) from a free-surface record.

    The plateau level u0 is the median of the record over the middle of the plateau (from 20 to
    70 % of ``plateau_duration`` = 2 L_f / c_L after the arrival, where the record first reaches
    half its maximum): the median, not the maximum, so that the lattice's ringing overshoot is
    not taken for the peak. The ringing's amplitude a is half the 5-95 % range of the record
    there, and delta = max(0.05 u0, 2 a) is the least change that is not ringing. After the
    plateau, the pullback starts where the record first falls below u0 - delta, and ends at the
    first local minimum that a rebound ends: a rise above the running minimum by a quarter of
    the drop, and by at least delta. du = u0 - that minimum. It counts only where there is such
    a rebound and ``spall_plane`` (broken bonds at a spall plane); otherwise du is NaN and
    ``why`` says why. ``dense_until``: the time after which the record is sampled only at the
    end-state checks (an auto run's settling, issue 22); a plateau or a pullback that reaches
    past it is not measured from such samples (NaN, and why).
    """
    nan = float("nan")
    if plateau_duration <= 0:
        return nan, nan, "no release wave (a piston drive)"
    if fsv.size < 5 or not np.all(np.isfinite(fsv)) or float(np.max(fsv)) <= 0:
        return nan, nan, "no free-surface signal"
    i_a = int(np.argmax(fsv >= 0.5 * float(np.max(fsv))))
    t_a = time[i_a]
    mid = (time >= t_a + 0.2 * plateau_duration) & (time <= t_a + 0.7 * plateau_duration)
    coarse = "after the free-surface record, where the run samples only its end-state checks"
    if t_a + 0.7 * plateau_duration > dense_until:
        return nan, nan, f"the plateau comes {coarse} (set outputs.output_interval to sample it)"
    if np.count_nonzero(mid) < 3:
        return nan, nan, "no plateau: the record is too short or too coarse"
    u0 = float(np.median(fsv[mid]))
    lo5, hi95 = np.percentile(fsv[mid], [5.0, 95.0])
    delta = max(0.05 * u0, float(hi95 - lo5))
    after = np.flatnonzero((time > t_a + 0.7 * plateau_duration) & (fsv < u0 - delta))
    if after.size == 0:
        return nan, nan, "no pullback beyond the plateau's ringing in the free-surface record"
    low = np.inf
    rebound = False
    for i in range(int(after[0]), fsv.size):
        v = float(fsv[i])
        if v < low:
            low = v
        elif v > low + max(0.25 * (u0 - low), delta):
            rebound = True
            break
    if rebound and time[i] > dense_until:
        return nan, nan, f"the pullback ends {coarse} (set outputs.output_interval to sample it)"
    if not rebound:
        return nan, nan, "no spall rebound in the free-surface record"
    if not spall_plane:
        return nan, nan, "no broken bonds at a spall plane"
    du = u0 - low
    return du, rho_cl * du / 2.0, "spall"


def spall_plane(state: EndState) -> bool:
    """Broken bonds at a spall plane: the rear piece has come off behind the damaged region (a
    through-crack), or a slab behind it, not the first, holds a local peak of damage of at
    least SPALL_DAMAGE."""
    if math.isfinite(state.rear_crack_depth) and state.rear_crack_depth > state.damaged_depth:
        return True
    prof = np.nan_to_num(state.profile, nan=0.0)
    behind = 0.5 * (state.edges[:-1] + state.edges[1:]) > state.damaged_depth
    for q in np.flatnonzero(behind):
        if q == 0:
            continue
        hi = prof[q + 1] if q + 1 < prof.size else 0.0
        if prof[q] >= SPALL_DAMAGE and prof[q] > prof[q - 1] and prof[q] >= hi:
            return True
    return False


# -- damage, pieces, voids and shielding at the end of a run (MODEL.md section 8) ----------
WHOLE = 0.9  # a row is whole when one piece holds this share of its particles in substantial
# pieces, those of at least SUBSTANTIAL_ROWS rows' worth of particles (loose fragments are not):
# a crack severs the sample only where it separates a piece at least this many rows thick
SUBSTANTIAL_ROWS = 3
SPALL_DAMAGE = 0.02  # broken share of a slab behind the damaged zone that marks a spall plane


def slab_of_rows(n_rows: int, bin_rows: int) -> np.ndarray:
    """Slab of each target row [n_rows]: B rows a slab; a last slab of a single row (which
    would hold only 90 degree bonds) joins the one before it."""
    n_slabs = -(-n_rows // bin_rows)
    if n_slabs > 1 and n_rows % bin_rows == 1:
        n_slabs -= 1
    return np.minimum(np.arange(n_rows) // bin_rows, n_slabs - 1)


def slab_edges(slab: np.ndarray, h: float, length: float) -> np.ndarray:
    """Slab edges (m), halfway between the last row of a slab and the first of the next."""
    first = np.flatnonzero(np.r_[True, np.diff(slab) > 0])
    edges = np.r_[(first - 0.5) * h, length]
    return np.clip(edges, 0.0, length)


def bonds_per_row(mask: np.ndarray, n_rows: int, n_cols: int) -> np.ndarray:
    """Count of a per-slot mask [3n] by direction and by the row of each slot's near end:
    [3, n_rows]. Slots are b = k n + p with particles row-major, a [3, rows, cols] block."""
    return mask.reshape(3, n_rows, n_cols).sum(axis=2)


def damage_profile(initial, broken, slab):
    """Broken / initial target bonds per slab, balanced over the three bond directions.

    ``initial`` and ``broken`` are [3, n_rows] (``bonds_per_row``). A bond belongs to the slab
    of its near end's row. Per slab, the fraction is the mean over the directions present of
    broken / initial of that direction: where a slab holds the three directions equally (every
    slab of a uniform lattice but the last, whose last row has only 90 degree bonds) it is
    broken / initial, and the last slab is not biased toward its 90 degree bonds. NaN where a
    slab has no bonds.
    """
    n_slabs = int(slab.max()) + 1
    frac = np.zeros(n_slabs)
    n_dir = np.zeros(n_slabs)
    for k in range(3):
        total = np.bincount(slab, weights=initial[k], minlength=n_slabs)
        gone = np.bincount(slab, weights=broken[k], minlength=n_slabs)
        has = total > 0
        frac[has] += gone[has] / total[has]
        n_dir += has
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n_dir > 0, frac / np.maximum(n_dir, 1), np.nan)


def slab_flags(slab, n_slabs, counted, whole, dominant, in_rear):
    """(severed [n_slabs], in_rear [n_slabs]) from the target's rows [n_rows]: a slab is severed
    where one of its ``counted`` rows is not whole, or its whole rows are of more than one
    piece (``dominant``); it is in the rear piece where all its counted rows are (``in_rear``).
    One pass over the rows (a per-slab count, and the least and greatest piece)."""
    severed = np.bincount(slab[counted & ~whole], minlength=n_slabs) > 0
    in_rear_slab = np.bincount(slab[counted & ~in_rear], minlength=n_slabs) == 0
    held = counted & whole
    lo = np.full(n_slabs, np.iinfo(np.int64).max)
    hi = np.full(n_slabs, np.iinfo(np.int64).min)
    np.minimum.at(lo, slab[held], dominant[held])
    np.maximum.at(hi, slab[held], dominant[held])
    severed |= lo < hi  # two pieces or more (a slab without whole rows has lo > hi)
    return severed, in_rear_slab


def contiguous_depths(severe: np.ndarray, sound: np.ndarray, edges: np.ndarray):
    """(damaged_depth, shielded_depth), m: the run of ``severe`` slabs from the impact face,
    and the run of ``sound`` slabs ending at the rear face."""
    n = severe.size
    k = 0
    while k < n and severe[k]:
        k += 1
    m = n
    while m > 0 and sound[m - 1]:
        m -= 1
    return float(edges[k] - edges[0]), float(edges[-1] - edges[m])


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


def row_pieces(label: np.ndarray, row: np.ndarray, n_rows: int):
    """(dominant piece [n_rows], its share of the row's members [n_rows]); -1, 0 where a row
    has no members. ``label`` and ``row`` are the members' piece labels and target rows."""
    dominant = np.full(n_rows, -1, np.int64)
    share = np.zeros(n_rows)
    if label.size == 0:
        return dominant, share
    key = row.astype(np.int64) * (int(label.max()) + 1) + label
    keys, counts = np.unique(key, return_counts=True)
    rows = keys // (int(label.max()) + 1)
    per_row = np.bincount(row, minlength=n_rows)
    order = np.lexsort((-counts, rows))  # by row, the largest piece first
    first = order[np.r_[True, np.diff(rows[order]) > 0]]
    dominant[rows[first]] = keys[first] % (int(label.max()) + 1)
    share[rows[first]] = counts[first] / per_row[rows[first]]
    return dominant, share


# void states (flag values of ``void_state``)
INTACT, CRACKED, COLLAPSED = 0, 1, 2


class VoidRims:
    """What the void classification needs, prepared once per run: per void, its rim particles
    (lattice indices, in rest-angle order) and the target bonds that touch its rim (in slot
    order).

    Linear in particles, bonds and voids (``rim_bonds``): a particle can lie on two voids' rims
    (the one particle between them), so a bond can touch two rims."""

    def __init__(self, sim):
        sc = sim.scene
        lat = sc.lattice
        voids = sc.microstructure.voids
        first = -lat.row_start * lat.n_cols
        self.rim = voids.rim + first
        self.rim_start = voids.rim_start
        self.bonds, self.bond_start = rim_bonds(
            self.rim, self.rim_start, lat.bond_j, sim.target_bond, lat.n_particles
        )
        self.area0 = polygon_areas(lat.x, lat.y, self.rim, self.rim_start, lat.width)
        self.x0, self.y0 = lat.x, lat.y
        self.width = lat.width


def rim_bonds(rim, rim_start, bond_j, target_bond, n_particles):
    """(bonds, bond_start): per void v, the slots ``b`` with ``target_bond[b]`` whose near end
    (``b % n``) or far end (``bond_j[b]``) is on v's rim, ascending, in
    ``bonds[bond_start[v]:bond_start[v + 1]]``.

    One pass: each particle's voids (a CSR of the rims by particle), each target bond with a rim
    end expanded into a (void, bond) pair per void of each end, and the pairs' unique sorted
    keys void * n_slots + b grouped by void (n log n in the rims' bonds)."""
    n = n_particles
    n_voids = rim_start.size - 1
    n_slots = bond_j.size
    rim = np.asarray(rim, np.int64)
    void_of = np.repeat(np.arange(n_voids, dtype=np.int64), np.diff(rim_start))
    order = np.argsort(rim, kind="stable")
    by_particle = void_of[order]  # the voids of particle p: by_particle[pstart[p]:pstart[p+1]]
    count = np.bincount(rim, minlength=n)
    pstart = np.zeros(n + 1, np.int64)
    np.cumsum(count, out=pstart[1:])
    near = np.tile(np.arange(n, dtype=np.int64), 3)
    far = np.asarray(bond_j, np.int64)
    cand = np.flatnonzero(target_bond & ((count[near] > 0) | (count[far] > 0)))
    keys = []
    for end in (near[cand], far[cand]):
        k = count[end]
        b = np.repeat(cand, k)
        # the position of each repeat within its particle's voids
        offset = np.arange(b.size) - np.repeat(np.cumsum(k) - k, k)
        v = by_particle[np.repeat(pstart[end], k) + offset]
        keys.append(v * n_slots + b)
    key = np.unique(np.concatenate(keys))
    bonds = (key % n_slots).astype(np.int64)
    start = np.zeros(n_voids + 1, np.int64)
    np.cumsum(np.bincount(key // n_slots, minlength=n_voids), out=start[1:])
    return bonds, start


def void_states(sim, rims: VoidRims, piece_size: np.ndarray, collapse_ratio: float):
    """(state [n_voids] int8, area ratio [n_voids]) of every void now.

    A rim particle is *held* when its piece of the target (``piece_size``, per particle) holds
    at least twice as many particles as the void's rim, so that loose rim fragments and a
    free-flying sample's drift do not move the measure, whatever the sample's width. The area
    ratio is that of the polygon of the held rim particles, now against at rest. A void is
    *collapsed* when that ratio is below ``collapse_ratio``; where its rim is destroyed (fewer
    than three rim particles held, or they span less than a quarter of the rim's rest area),
    the whole rim's polygon decides: shrunk (ratio below 1), the void was crushed into rubble
    and is collapsed; opened, it is cracked. Otherwise it is *cracked* when a bond of its rim
    has broken, and *intact* when none has.
    """
    n_voids = rims.rim_start.size - 1
    state = np.zeros(n_voids, np.int8)
    ratio = np.zeros(n_voids)
    broken = sim.state != 1
    for v in range(n_voids):
        idx = rims.rim[rims.rim_start[v] : rims.rim_start[v + 1]]
        keep = idx[piece_size[idx] >= 2 * idx.size]
        one = np.array([0, keep.size])
        a0 = polygon_areas(rims.x0, rims.y0, keep, one, rims.width)[0] if keep.size >= 3 else 0
        destroyed = not (keep.size >= 3 and a0 >= 0.25 * rims.area0[v])
        if not destroyed:
            r = polygon_areas(sim.x, sim.y, keep, one, rims.width)[0] / a0
        else:
            full = np.array([0, idx.size])
            r = polygon_areas(sim.x, sim.y, idx, full, rims.width)[0] / rims.area0[v]
        ratio[v] = r
        rim_bonds = rims.bonds[rims.bond_start[v] : rims.bond_start[v + 1]]
        if r < collapse_ratio or (destroyed and r < 1.0):
            state[v] = COLLAPSED
        elif np.any(broken[rim_bonds]):
            state[v] = CRACKED
        else:
            state[v] = INTACT
    return state, ratio


@dataclass
class EndState:
    """The end-state diagnostics of a Simulation at one moment (see ``assess``)."""

    damage_fraction: float
    profile: np.ndarray  # [n_slabs]
    edges: np.ndarray  # [n_slabs + 1], m
    severed: np.ndarray  # [n_slabs] bool: a through-crack or fragmentation crosses the slab
    severe: np.ndarray  # [n_slabs] bool: severely fractured (damage or severed)
    sound: np.ndarray  # [n_slabs] bool: not severe, and wholly in the rear piece
    damaged_depth: float
    shielded_depth: float  # NaN where nothing is severely fractured
    severe_fracture: bool
    rear_crack_depth: float  # front edge of the rear piece; NaN where one piece spans all
    n_pieces: int
    void_state: np.ndarray  # [n_voids] int8
    void_area_ratio: np.ndarray  # [n_voids]

    def same_as(self, other: EndState, tolerance: float) -> bool:
        """The settling test: damage within ``tolerance``, and the same severe slabs, shielded
        region and void states."""
        return (
            abs(self.damage_fraction - other.damage_fraction) <= tolerance
            and np.array_equal(self.severe, other.severe)
            and np.array_equal(self.sound, other.sound)
            and np.array_equal(self.void_state, other.void_state)
        )


def assess(sim, rims: VoidRims | None = None) -> EndState:
    """Damage profile, severity, pieces, shielding and void states of the present state."""
    from lsmstudy.kernels.pieces import piece_labels

    sc = sim.scene
    lat = sc.lattice
    h = ROW_SPACING * lat.d
    first_row = -lat.row_start
    n_rows = sc.n_target_rows
    broken = sim.state != 1
    slab = slab_of_rows(n_rows, sc.bin_rows)
    edges = slab_edges(slab, h, sc.length)
    rows = slice(first_row, first_row + n_rows)  # the target's (a trap plate's follow)
    initial = bonds_per_row(sim.target_bond, lat.n_rows, lat.n_cols)[:, rows]
    gone = bonds_per_row(sim.target_bond & broken, lat.n_rows, lat.n_cols)[:, rows]
    profile = damage_profile(initial, gone, slab)
    # pieces of the target, and which one holds each row
    label = piece_labels(lat.bond_j, sim.state, sc.is_target)
    members = np.flatnonzero(sc.is_target)
    lab = label[members]
    size = np.bincount(lab, minlength=lat.n_particles)[lab]
    # loose fragments (pieces of fewer than three rows' worth of particles) sever nothing: a row
    # is judged by its particles in substantial pieces; a row with none is rubble
    big = size >= SUBSTANTIAL_ROWS * lat.n_cols
    dominant, share = row_pieces(lab[big], lat.row[members[big]].astype(np.int64), n_rows)
    has_members = np.bincount(lat.row[members].astype(np.int64), minlength=n_rows) > 0
    whole = share >= WHOLE
    # the rear piece: the substantial piece of the rear-most row that has one. Rows behind it
    # hold loose fragments only (a scab thinner than SUBSTANTIAL_ROWS rows, a few loose
    # particles): they are not the sample, and neither sever it nor cut its shielded region
    held = np.flatnonzero(dominant >= 0)
    rear = dominant[held[-1]] if held.size else -1
    # (no substantial piece anywhere: all is rubble, and nothing is the rear piece)
    tail = np.arange(n_rows) > held[-1] if held.size else np.zeros(n_rows, bool)
    in_rear = whole & (dominant == rear)
    n_slabs = profile.size
    severed, in_rear_slab = slab_flags(slab, n_slabs, has_members & ~tail, whole, dominant, in_rear)
    with np.errstate(invalid="ignore"):
        heavy = np.nan_to_num(profile, nan=0.0) >= sc.severe_damage
    severe = heavy | severed
    sound = ~severe & in_rear_slab
    severe_fracture = bool(np.any(severe) or not np.all(in_rear_slab))
    damaged, shielded = contiguous_depths(severe, sound, edges)
    not_rear = np.flatnonzero(~in_rear & has_members & ~tail)
    rear_crack = float((not_rear.max() + 0.5) * h) if not_rear.size else math.nan
    n_pieces = int(np.unique(dominant[whole]).size)
    if rims is not None:
        piece_size = np.zeros(lat.n_particles, np.int64)
        piece_size[members] = size
        vs, ratio = void_states(sim, rims, piece_size, sc.collapse_ratio)
    else:
        vs, ratio = np.zeros(0, np.int8), np.zeros(0)
    return EndState(
        damage_fraction=sim.damage_fraction(),
        profile=profile,
        edges=edges,
        severed=severed,
        severe=severe,
        sound=sound,
        damaged_depth=damaged,
        shielded_depth=shielded if severe_fracture else math.nan,
        severe_fracture=severe_fracture,
        rear_crack_depth=min(rear_crack, sc.length) if math.isfinite(rear_crack) else rear_crack,
        n_pieces=n_pieces,
        void_state=vs,
        void_area_ratio=ratio,
    )


def _share(flag: np.ndarray, among: np.ndarray) -> float:
    return float(np.mean(flag[among])) if among.any() else math.nan


def trap_energy(sim) -> tuple[float, float]:
    """(energy, x-momentum) a trap plate holds now: its particles' kinetic energy (translation
    and rotation) and its bonds' strain energy (J/m, kg/s); (0, 0) without a trap. What the
    trap holds is what the shock carried out through the rear face: the trap is part of the
    system, so the ledger closes over it as over the target."""
    from lsmstudy.kernels.bonds import bond_energy

    sc = sim.scene
    lat = sc.lattice
    if not sc.n_trap_rows:
        return 0.0, 0.0
    trap = lat.row >= sc.n_target_rows
    sp = sc.springs
    kinetic = 0.5 * sp.mass * float(np.sum(sim.vx[trap] ** 2 + sim.vy[trap] ** 2))
    kinetic += 0.5 * sp.inertia * float(np.sum(sim.omega[trap] ** 2))
    own = np.tile(trap, 3)  # a slot's near end in the trap: its far end is too (no bond across)
    slots = sim.slots._replace(state=np.where(own, sim.slots.state, 0).astype(np.uint8))
    strain = float(bond_energy(slots, sim.particles, sim.constants, sc.rotation))
    return kinetic + strain, sp.mass * float(np.sum(sim.vx[trap]))


def end_state(sim, state: EndState, data: dict, coords: dict) -> None:
    """Write an EndState and the damage map into a run's outputs."""
    sc = sim.scene
    lat = sc.lattice
    data["trap_energy"], data["trap_momentum"] = trap_energy(sim)
    coords["depth"] = 0.5 * (state.edges[:-1] + state.edges[1:])
    data["damage_profile"] = state.profile
    data["slab_severed"] = state.severed.astype(np.int8)
    data["damaged_depth"] = state.damaged_depth
    data["shielded_depth"] = state.shielded_depth
    data["severe_fracture"] = np.int8(state.severe_fracture)
    data["rear_crack_depth"] = state.rear_crack_depth
    data["n_pieces"] = np.int32(state.n_pieces)
    broken = sim.state != 1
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
    n_slabs = state.profile.size
    if n_voids:
        collapsed = state.void_state == COLLAPSED
        intact = state.void_state == INTACT
        coords["void"] = np.arange(n_voids)
        data["void_area_ratio"] = state.void_area_ratio
        data["void_state"] = state.void_state
        data["void_depth"] = voids.centre_x
        data["void_size"] = voids.diameter
        data["void_collapse_profile"] = void_collapse_profile(
            voids.centre_x, collapsed, state.edges
        )
        data["collapsed_void_fraction"] = float(np.mean(collapsed))
        near = voids.centre_x < 0.5 * sc.length
        data["near_collapsed_fraction"] = _share(collapsed, near)
        data["far_collapsed_fraction"] = _share(collapsed, ~near)
        data["far_intact_fraction"] = _share(intact, ~near)
    else:
        data["void_collapse_profile"] = np.full(n_slabs, np.nan)
        for name in (
            "collapsed_void_fraction",
            "near_collapsed_fraction",
            "far_collapsed_fraction",
            "far_intact_fraction",
        ):
            data[name] = math.nan
