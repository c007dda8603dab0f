"""The plate-impact scene (MODEL.md section 6): a resolved case built into an initial state.

The target occupies lattice rows 0 .. n_rows-1 (the impact face is row 0, at x = 0); a flyer
occupies rows -n_flyer .. -1 and continues the lattice, so its front row touches the target at
t = 0 with no bond across the face. A piston instead moves row 0 at constant velocity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from lsmstudy.model.case import AUTO, CaseError
from lsmstudy.model.clock import clock, time_step_limit
from lsmstudy.model.flyer import Flyer, build_flyer, interface_stiffness
from lsmstudy.model.lattice import (
    ROW_SPACING,
    Lattice,
    coordination,
    row_chunks,
    triangular_lattice,
)
from lsmstudy.model.materials import (
    Material,
    Springs,
    effective_constants,
    resolve_material,
    springs,
)
from lsmstudy.model.microstructure import (
    Microstructure,
    build_microstructure,
    removed_sites,
    streams,
)
from lsmstudy.model.strip import Strip, plan_strip


def flyer_note(case: dict) -> str | None:
    """What a flyer of another material is in the lattice, in a sentence for the user (None:
    the flyer is the target's own): what is exact, what was given up, that it is elastic."""
    flyer = build_flyer(case, target_material(case), 0, 0)
    if flyer is None:
        return None
    fmat, spr, plane = flyer.material, flyer.springs, flyer.plane
    text = f"flyer {fmat.name}: density {fmat.density:g} kg/m3 and c_L {spr.c_l:.0f} m/s exact" + (
        " (plane stress: the thin plate's c_L, sqrt(E / (rho (1 - nu^2))), as for the target)"
        if plane == "stress"
        else ""
    )
    if flyer.clamped:
        nu = fmat.poisson_ratio
        _, nu_eff = effective_constants(fmat, plane)
        c_s = math.sqrt(fmat.youngs_modulus / (2 * (1 + nu) * fmat.density))
        text += (
            f"; its Poisson's ratio {nu:g} (nu' = {nu_eff:.3f}) is beyond the lattice's nu' <= "
            f"1/3, so its shear stiffness is given up (k_s = 0: c_S {spr.c_s:.0f} m/s against "
            f"{c_s:.0f})"
        )
    return text + "; elastic (its bonds do not break). Recorded as used.drive.*"


@dataclass(frozen=True)
class Scene:
    """Everything one case needs to run, every "auto" resolved: the only reader of the case.

    Per-particle arrays are [n], per-slot [3n]. Frozen: a variant of a scene is made with
    ``dataclasses.replace(scene, dt=...)`` (or through ``assemble_scene``'s overrides), never by
    editing one that a Simulation may hold.
    """

    case: dict
    material: Material
    springs: Springs
    lattice: Lattice
    velocity0: np.ndarray  # [n, 2] initial velocity, m/s
    inv_mass: np.ndarray  # [n] 1/kg; 0 for a piston row
    bond_state: np.ndarray  # [3n] uint8, 1 intact
    bond_energy_limit: np.ndarray  # [3n] E_b, J (per m thickness)
    chunk_rows: np.ndarray  # row bounds of the bond kernel's chunks
    coordination: np.ndarray  # [n] intact bonds at t = 0
    present: np.ndarray  # [n] bool: the site holds a particle (not inside a void)
    is_target: np.ndarray  # [n] bool: a present particle of the target
    rear_idx: np.ndarray  # particles of the rear row
    piston_idx: np.ndarray  # particles driven by the piston
    n_target_rows: int
    length: float  # impact face to rear row, m
    flyer_length: float  # flyer thickness as built, m (0 for a piston)
    dt: float
    time_step_factor: float
    max_time_step_factor: float
    end_time: float  # explicit: the end; auto: the earliest end
    max_end_time: float  # explicit: = end_time; auto: the cap
    settle_window: float
    settle_tolerance: float
    auto_end: bool
    output_interval: float
    sparse_settling: bool  # after the record, samples only at the end-state checks (auto interval)
    rotation: bool
    contacts: bool
    fracture: bool
    gamma: float
    friction_velocity: float
    rear_impedance: float
    piston_velocity: float  # the drive velocity (m/s), which the piston books its work with
    contact_skin: float  # m
    energy_tolerance: float
    n_probes: int
    bin_rows: int
    severe_damage: float
    collapse_ratio: float
    microstructure: Microstructure | None = None
    bond_energy: float = math.inf  # E_b (= E_s*) of the criterion before disorder and grains, J
    tension_weight: float = 1.0  # E_s* / E_n*: the weight of E_n in the criterion
    reference_diameter: float = math.nan  # griffith: d_ref of E_b (m); NaN otherwise
    flyer: Flyer | None = None  # a flyer of another material (None: the target's own)

    @property
    def flyer_end(self) -> int:
        """Particles [0, flyer_end) are a flyer of another material (0: none): the kernels give
        them the flyer's springs and mass (``kernels.state.Constants``)."""
        return 0 if self.flyer is None else self.flyer.n_particles

    @property
    def flyer_springs(self) -> Springs:
        """The flyer's springs (the target's where the flyer is of the target's material)."""
        return self.springs if self.flyer is None else self.flyer.springs

    @property
    def flyer_gamma(self) -> float:
        """The flyer's bond dashpot, 2 zeta sqrt(k_n m / 2) of its own springs and mass."""
        if self.flyer is None:
            return self.gamma
        fs = self.flyer.springs
        return 2.0 * self.case["numerics"]["damping_ratio"] * math.sqrt(fs.k_n * fs.mass / 2.0)

    @property
    def interface_stiffness(self) -> float:
        """Normal stiffness of a contact between a particle of the flyer and one of the target:
        the two half-springs of a bond, 2 k_n of each side, in series (k_n for one material)."""
        if self.flyer is None:
            return self.springs.k_n
        return interface_stiffness(self.flyer.springs.k_n, self.springs.k_n)

    @property
    def n_particles(self) -> int:
        return self.lattice.n_particles

    def used(self) -> dict:
        """What the run used where the case says "auto" or gives a derived value (for the
        dataset's attributes, ``used.*``)."""
        return {
            "numerics.rotation": "true" if self.rotation else "false",
            "numerics.contacts": "true" if self.contacts else "false",
            "numerics.fracture": "true" if self.fracture else "false",
            "numerics.time_step": self.dt,
            "numerics.time_step_factor": self.time_step_factor,
            "numerics.max_time_step_factor": self.max_time_step_factor,
            "numerics.end_time": self.end_time,  # the run replaces it by its actual end
            "numerics.max_end_time": self.max_end_time,
            "numerics.settle_window": self.settle_window,
            "numerics.friction_velocity": self.friction_velocity,
            "numerics.damping_coefficient": self.gamma,
            "numerics.contact_skin": self.contact_skin,
            "numerics.energy_tolerance": self.energy_tolerance,
            "outputs.output_interval": self.output_interval,
            **(
                {"fracture.bond_energy": self.bond_energy}
                if math.isfinite(self.bond_energy)
                else {}
            ),
            **(
                {"fracture.tensile_bond_energy": self.bond_energy / self.tension_weight}
                if math.isfinite(self.bond_energy) and self.tension_weight != 1.0
                else {}
            ),
            **(
                {"fracture.reference_diameter": self.reference_diameter}
                if math.isfinite(self.reference_diameter)
                else {}
            ),
            "material.density": self.material.density,
            "material.youngs_modulus": self.material.youngs_modulus,
            "material.poisson_ratio": self.material.poisson_ratio,
            "material.fracture_energy": self.material.fracture_energy,
            **{
                f"material.{k}": getattr(self.material, k)
                for k in ("tensile_fracture_energy", "shear_fracture_energy")
                if getattr(self.material, k) is not None
            },
            "material.friction_coefficient": self.material.friction_coefficient,
            "springs.normal_stiffness": self.springs.k_n,
            "springs.shear_stiffness": self.springs.k_s,
            "springs.mass": self.springs.mass,
            **({} if self.flyer is None else self.flyer.used(self.material, self.springs)),
            **({} if self.flyer is None else {"drive.damping_coefficient": self.flyer_gamma}),
            **(
                {"sample.trap_thickness": self.n_trap_rows * ROW_SPACING * self.springs.d}
                if self.n_trap_rows
                else {}
            ),
        }

    @property
    def n_trap_rows(self) -> int:
        """Rows of the trap plate behind the rear face (0: none)."""
        return int(self.lattice.n_rows + self.lattice.row_start - self.n_target_rows)


def _is_uniform_in_y(case: dict) -> bool:
    return (
        case["voids"]["porosity"] == 0
        and case["grains"]["size"] == 0
        and case["fracture"]["weibull_modulus"] == 0
    )


def target_material(case: dict) -> Material:
    """The target's material of a resolved case: its preset with the keys given over it."""
    return resolve_material(
        {k: v for k, v in case["material"].items() if v is not None and k != "plane"}
    )


def geometry(case: dict):
    """(material, springs, target rows, columns, flyer rows) of a resolved case."""
    mat = target_material(case)
    spr = springs(mat, case["sample"]["particle_diameter"], case["material"]["plane"])
    h = ROW_SPACING * spr.d
    s, drv = case["sample"], case["drive"]
    n_rows = max(4, round(s["length"] / h) + 1)
    n_cols = max(3, round(s["width"] / spr.d))
    n_flyer = max(2, round(drv["thickness"] / h)) if drv["kind"] == "flyer" else 0
    return mat, spr, n_rows, n_cols, n_flyer


def trap_rows(case: dict, n_rows: int, n_flyer: int, d: float) -> int:
    """Rows of the momentum-trap plate behind the rear face (0 unless ``rear = "trap"``).

    The trap continues the lattice behind the target's last row, one row spacing on, with no
    bond across the face (they meet by contact only, like flyer and target) and no bond of its
    own that can break. ``auto``: twice the flyer's rows. A compressive pulse is 2 L_f long, so
    a trap L_f thick returns its rear's release to the face just as the pulse's tail passes
    it; the face's contact and the front's finite rise delay the tail, and the face then holds
    tension (a 200 m/s dense run tore a rear row off at L_f, none at 2 L_f: docs/model.md
    section 6). Behind a piston (a sustained shock), the target's own rows."""
    s = case["sample"]
    if s["rear"] != "trap":
        return 0
    if s["trap_thickness"] == AUTO:
        return max(2, 2 * n_flyer if n_flyer else n_rows)
    return max(2, round(float(s["trap_thickness"]) / (ROW_SPACING * d)))


def switches(case: dict) -> tuple[bool, bool]:
    """(rotation, contacts) as the case asks, ``auto`` resolved.

    ``auto`` turns a feature off only where it cannot matter. An explicit ``false`` where it
    does matter is refused: without rotation, fragments and cracked material resist rigid
    rotation and break bonds they should not; without contacts, particles that meet without a
    bond pass through each other and the energy of their meeting goes unbooked.
    """
    num, crit = case["numerics"], case["fracture"]["criterion"]
    needs_rotation = not (_is_uniform_in_y(case) and crit == "none")
    needs_contacts = (
        case["drive"]["kind"] == "flyer" or crit != "none" or case["voids"]["porosity"] > 0
    )
    rotation, contacts = num["rotation"], num["contacts"]
    if rotation == AUTO:
        rotation = needs_rotation
    elif not rotation and needs_rotation:
        why = [
            w
            for w, on in (
                ("voids", case["voids"]["porosity"] > 0),
                ("grains", case["grains"]["size"] > 0),
                ("bond disorder", case["fracture"]["weibull_modulus"] > 0),
                (f"fracture (criterion {crit})", crit != "none"),
            )
            if on
        ]
        raise CaseError(
            "numerics.rotation",
            f"false is refused for a scene with {' and '.join(why)}: particles there turn, and "
            "a lattice without rotation makes fragments resist rigid rotation and break bonds "
            'they should not. Remove the key (or set it to "auto"); auto turns rotation off '
            "only where symmetry keeps every rotation zero (a y-uniform scene without fracture)",
        )
    if contacts == AUTO:
        contacts = needs_contacts
    elif not contacts and needs_contacts:
        why = [
            w
            for w, on in (
                ("a flyer (it meets the target by contact only)", case["drive"]["kind"] == "flyer"),
                (f"fracture (criterion {crit})", crit != "none"),
                ("voids (their walls can meet)", case["voids"]["porosity"] > 0),
            )
            if on
        ]
        raise CaseError(
            "numerics.contacts",
            f"false is refused for a scene with {' and '.join(why)}: particles without a bond "
            "would pass through each other, and the energy of their meeting would go "
            'unbooked. Remove the key (or set it to "auto"); auto turns contacts off only '
            "where no two unbonded particles can meet",
        )
    return bool(rotation), bool(contacts)


def case_strip(case: dict) -> Strip | None:
    """The periodic strip a resolved case runs on (``model.strip``); None: its whole width."""
    _, spr, _, n_cols, _ = geometry(case)
    return plan_strip(case, n_cols, spr.d)


def check_probes(n_probes: int, length: float, d: float) -> None:
    """Refuse probe planes whose 2 d slabs would overlap on the built sample (length m)."""
    if n_probes > 0 and length / (n_probes + 1) < 2 * d:
        fit = max(0, math.floor(length / (2 * d)) - 1)
        raise CaseError(
            "outputs.n_probes",
            f"{n_probes} probe planes would stand {length / (n_probes + 1):.4g} m apart, "
            f"closer than their slabs' width 2 d = {2 * d:g} m, so the slabs would overlap; "
            f"at most {fit} fit in the {length:.4g} m sample as built",
        )


def describe(case: dict, check_voids: bool = True) -> dict:
    """Size and cost of a resolved case without building it: sites, particles, steps.

    Raises what building would (an unstable time step; with ``check_voids``, an unreachable
    porosity, found by placing the voids).
    """
    mat, spr, n_rows, n_cols, n_flyer = geometry(case)
    h = ROW_SPACING * spr.d
    rotation, contacts = switches(case)
    flyer = build_flyer(case, mat, n_flyer, n_cols)
    times = clock(
        case, spr, rotation, (n_rows - 1) * h, n_flyer * h, None if flyer is None else flyer.springs
    )
    check_probes(case["outputs"]["n_probes"], (n_rows - 1) * h, spr.d)
    n_sites = (n_rows + n_flyer + trap_rows(case, n_rows, n_flyer, spr.d)) * n_cols
    removed = 0
    v = case["voids"]
    if check_voids and v["porosity"] > 0:
        rng = streams(case["seed"])[0]
        removed = removed_sites(
            v["porosity"], v["diameter"], v["spread"], n_rows, n_cols, spr.d, rng
        )
    strip = plan_strip(case, n_cols, spr.d)
    columns = n_cols if strip is None else strip.columns
    return {
        "n_sites": n_sites,
        # what runs: the strip's sites (model.strip), the same as n_sites without one
        "run_sites": n_sites // n_cols * columns,
        "strip_columns": columns,
        "n_cols": n_cols,
        "n_particles": n_sites - removed,
        "n_steps": math.ceil(times.end_time / times.dt - 1e-9),
        "max_steps": math.ceil(times.max_end_time / times.dt - 1e-9),
        "time_step": times.dt,
        "end_time": times.end_time,
        "max_end_time": times.max_end_time,
        "settle_window": times.settle_window,
        "auto_end": times.auto_end,
        "rotation": rotation,
        "contacts": contacts,
    }


def time_step_factor_limit(case: dict) -> float:
    """The largest stable ``numerics.time_step_factor`` of a resolved case: its lattice's, with
    its rotation and damping, and with a flyer of another material the smallest of the
    target's, the flyer's and their interface's (``clock.time_step_limit``, which ``clock``
    refuses a case above)."""
    mat, spr, _, n_cols, n_flyer = geometry(case)
    rotation, _ = switches(case)
    flyer = build_flyer(case, mat, n_flyer, n_cols)
    springs_f = None if flyer is None else flyer.springs
    return time_step_limit(spr, rotation, case["numerics"]["damping_ratio"], springs_f)[0]


def build_scene(case: dict) -> Scene:
    """Build the initial state of a resolved case (see ``lsmstudy.model.case.resolve_case``)."""
    mat, spr, n_rows, n_cols, n_flyer = geometry(case)
    d = spr.d
    h = ROW_SPACING * d
    drv = case["drive"]
    n_trap = trap_rows(case, n_rows, n_flyer, d)
    lat = triangular_lattice(-n_flyer, n_flyer + n_rows + n_trap, n_cols, d, periodic=True)
    n = lat.n_particles
    bond_state = lat.bond_exists.astype(np.uint8)
    # no bond crosses the impact face: flyer and target meet by contact only; nor the rear
    # face into a trap plate (the slots of directions 1 and 2 reach the next row)
    bond_state[n:][np.tile(lat.row == -1, 2)] = 0
    bond_state[n:][np.tile(lat.row == n_rows - 1, 2)] = 0
    is_target = (lat.row >= 0) & (lat.row < n_rows)
    v0 = np.zeros((n, 2))
    inv_mass = np.full(n, 1.0 / spr.mass)
    piston_idx = np.zeros(0, np.int64)
    flyer = build_flyer(case, mat, n_flyer, lat.n_cols)
    if flyer is not None:
        inv_mass[: flyer.n_particles] = 1.0 / flyer.springs.mass
    if drv["kind"] == "flyer":
        v0[lat.row < 0, 0] = drv["velocity"]
    else:
        piston_idx = np.flatnonzero(lat.row == 0)
        v0[piston_idx, 0] = drv["velocity"]
        inv_mass[piston_idx] = 0.0
    rear_idx = np.flatnonzero(lat.row == n_rows - 1)
    check_probes(case["outputs"]["n_probes"], (n_rows - 1) * h, d)
    micro = build_microstructure(case, n_rows, n_cols, d, n_flyer * n_cols, lat)
    trap = lat.row >= n_rows
    if micro.voids is not None:
        # no bond reaches into a void
        present = micro.present
        bond_state[~(present[lat.bond_i] & present[lat.bond_j])] = 0
    setup = Setup(
        lat, v0, inv_mass, is_target, rear_idx, piston_idx, n_rows, (n_rows - 1) * h,
        n_flyer * h, micro.present,
    )  # fmt: skip
    scene = assemble_scene(
        case,
        bond_state,
        mat,
        spr,
        setup,
        bond_factor=micro.bond_factor,
        microstructure=micro,
        flyer=flyer,
        elastic=trap,
    )
    return scene


def bond_energy(fracture: dict, mat: Material, spr: Springs) -> tuple[float, float]:
    """(E_b, d_ref): the bond energy of the criterion (J per m thickness) and, for griffith,
    the reference diameter it is defined at (m; NaN otherwise). MODEL.md section 4. With two
    failure energies E_b is the shear limit E_s* (``bond_limits``).

    griffith: ``E_b = G_c d_ref / 2 (d / d_ref)^2``. With ``d_ref = d`` (``auto``) this is
    ``G_c d / 2``: the energy per unit crack length (two bonds per length d of a straight crack
    along a row) is G_c at every d, and the failure strains scale as ``d^(-1/2)``. With a fixed
    ``d_ref`` the bond's failure strain ``sqrt(2 E_b / k) / d`` (k_n, k_s do not depend on d)
    is that of the lattice at ``d_ref`` at every d, and the energy per crack length is
    ``G_c d / d_ref``. strain: ``E_b = 1/2 k_n (eps_c d)^2`` (failure strain eps_c held).
    """
    d = spr.d
    crit = fracture["criterion"]
    if crit == "griffith":
        d_ref = reference_diameter(fracture, mat, d)
        return mat.shear_energy * d_ref / 2.0 * (d / d_ref) ** 2, d_ref
    if crit == "strain":
        return 0.5 * spr.k_n * (fracture["critical_strain"] * d) ** 2, math.nan
    return math.inf, math.nan


def reference_diameter(fracture: dict, mat: Material, d: float) -> float:
    """d_ref of the griffith rule: the key's, else a calibrated preset's own, else d."""
    ref = fracture["reference_diameter"]
    if ref != AUTO:
        return float(ref)
    return d if mat.reference_diameter is None else float(mat.reference_diameter)


def tension_weight(fracture: dict, mat: Material) -> float:
    """w = E_s* / E_n* = G_s / G_t, the weight of a bond's tensile energy in the criterion
    ``w E_n + E_s >= E_s*`` (the same as ``E_n / E_n* + E_s / E_s* >= 1``); 1 for one energy
    and for the strain criterion."""
    if fracture["criterion"] != "griffith":
        return 1.0
    return mat.shear_energy / mat.tensile_energy


class Setup(NamedTuple):
    """A built sample before its scene: the lattice, each particle's initial velocity [n, 2],
    inverse mass, target flag and presence, the rear's and the piston's particles, the target's
    rows, its length and the flyer's (m)."""

    lattice: Lattice
    velocity: np.ndarray
    inv_mass: np.ndarray
    is_target: np.ndarray
    rear_idx: np.ndarray
    piston_idx: np.ndarray
    n_rows: int
    length: float
    flyer_length: float
    present: np.ndarray | None = None


def assemble_scene(
    case: dict,
    bond_state: np.ndarray,
    mat: Material,
    spr: Springs,
    setup: Setup,
    bond_factor: np.ndarray | None = None,
    microstructure: Microstructure | None = None,
    flyer: Flyer | None = None,
    elastic: np.ndarray | None = None,
    **overrides,
) -> Scene:
    """The scene of a given lattice and initial velocity: springs, fracture, switches, clock.

    ``build_scene`` calls this for the plate impact; tests call it for other set-ups (two
    particles, a pulse in a strip). ``overrides`` replace resolved fields by name (``dt=...``,
    ``friction_velocity=...``): the way a test bypasses a guard on purpose.
    """
    lat, v0, inv_mass, is_target, rear_idx, piston_idx, n_rows, length, flyer_length, present = (
        setup
    )
    n = lat.n_particles
    d = spr.d
    s, drv, num = case["sample"], case["drive"], case["numerics"]
    crit = case["fracture"]["criterion"]
    e_b, d_ref = bond_energy(case["fracture"], mat, spr)
    bond_energy_limit = np.full(lat.n_slots, e_b)
    if bond_factor is not None and math.isfinite(e_b):
        bond_energy_limit *= bond_factor
    if flyer is not None:
        # an elastic flyer: none of its slots breaks (a flyer's slots are its particles')
        bond_energy_limit.reshape(3, n)[:, : flyer.n_particles] = math.inf
    if elastic is not None:
        # particles whose slots never break (a trap plate)
        bond_energy_limit.reshape(3, n)[:, np.asarray(elastic, bool)] = math.inf
    bond_state = np.asarray(bond_state, np.uint8).copy()
    present = np.ones(n, bool) if present is None else present
    inv_mass = np.where(present, inv_mass, 0.0)
    is_target = is_target & present

    rotation, contacts = switches(case)
    times = clock(
        case, spr, rotation, length, flyer_length, None if flyer is None else flyer.springs
    )
    c = num["time_step_factor"]
    v_eps = num["friction_velocity"]
    if v_eps == AUTO:
        v_eps = 0.05 * drv["velocity"]
    gamma = 2.0 * num["damping_ratio"] * math.sqrt(spr.k_n * spr.mass / 2.0)
    rear_impedance = mat.density * spr.c_l * d if s["rear"] == "absorbing" else 0.0
    out = case["outputs"]
    fields = dict(
        case=case,
        material=mat,
        springs=spr,
        lattice=lat,
        velocity0=v0,
        inv_mass=inv_mass,
        bond_state=bond_state,
        bond_energy_limit=bond_energy_limit,
        chunk_rows=row_chunks(lat.n_rows),
        coordination=coordination(n, lat.bond_j, bond_state == 1),
        present=present,
        is_target=is_target,
        rear_idx=rear_idx,
        piston_idx=piston_idx,
        n_target_rows=n_rows,
        length=length,
        flyer_length=flyer_length,
        dt=times.dt,
        time_step_factor=c,
        max_time_step_factor=times.max_time_step_factor,
        end_time=times.end_time,
        max_end_time=times.max_end_time,
        settle_window=times.settle_window,
        settle_tolerance=float(num["settle_tolerance"]),
        auto_end=times.auto_end,
        output_interval=times.output_interval,
        sparse_settling=times.sparse_settling,
        rotation=bool(rotation),
        contacts=bool(contacts),
        fracture=crit != "none",
        gamma=gamma,
        friction_velocity=float(v_eps),
        rear_impedance=rear_impedance,
        piston_velocity=float(drv["velocity"]),
        contact_skin=float(num["contact_skin"]) * d,
        energy_tolerance=float(num["energy_tolerance"]),
        n_probes=int(out["n_probes"]),
        bin_rows=int(out["bin_rows"]),
        severe_damage=float(out["severe_damage"]),
        collapse_ratio=float(out["collapse_ratio"]),
        microstructure=microstructure,
        bond_energy=float(e_b),
        tension_weight=float(tension_weight(case["fracture"], mat)),
        reference_diameter=float(d_ref),
        flyer=flyer,
    )
    unknown = set(overrides) - set(fields)
    if unknown:
        raise TypeError(f"no scene field {', '.join(sorted(unknown))}")
    fields.update(overrides)
    return Scene(**fields)
