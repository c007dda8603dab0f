"""The time loop: one case from its initial state to a dataset (MODEL.md sections 7 and 8).

``simulate(case)`` resolves the case, builds the scene, runs it and returns an xarray Dataset.
The loop itself runs in numba (``kernels.integrate.advance``), called once per output sample;
outputs, the validity guard and progress live here.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from . import __version__
from .case import resolve_case
from .diagnostics import (
    bonds_per_row,
    contiguous_depths,
    damage_profile,
    free_surface_velocity,
    make_probes,
    particle_damage,
    probe_velocity,
    pullback,
    slab_edges,
    void_collapse_profile,
)
from .lattice import ROW_SPACING
from .microstructure import polygon_areas
from .scene import Scene, build_scene


class ModelValidityError(RuntimeError):
    """The case left what the model can represent; ``status`` names why."""

    def __init__(self, status: str, message: str, time: float):
        self.status = status
        self.time = time
        super().__init__(f"{status} at t = {time:.4g} s: {message}")


_COMPILE_TIME: list[float] = []


def _kernels():
    from .kernels import bonds, contacts, integrate

    return bonds, contacts, integrate


def warm_up() -> float:
    """Compile (or load from the numba cache) every kernel on a tiny scene; returns seconds."""
    if _COMPILE_TIME:
        return 0.0
    t0 = _time.perf_counter()
    tiny = {
        "sample": {"length": 60e-6, "width": 40e-6, "particle_diameter": 10e-6},
        "drive": {"kind": "flyer", "thickness": 20e-6, "velocity": 10.0},
        "numerics": {"end_time": 2e-9, "damping_ratio": 0.1, "rotation": True},
        "outputs": {"n_probes": 1},
    }
    Simulation(build_scene(resolve_case(tiny))).run()
    _COMPILE_TIME.append(_time.perf_counter() - t0)
    from .numba_cache import mark_warm

    mark_warm()
    return _COMPILE_TIME[0]


class Simulation:
    """The state of one running case (structure of arrays) and its time loop."""

    def __init__(self, scene: Scene, threads: int | None = None):
        from .kernels.integrate import N_ACC

        self.scene = scene
        self.threads = threads
        lat = scene.lattice
        n = lat.n_particles
        self.x = lat.x.copy()
        self.y = lat.y.copy()
        self.th = np.zeros(n)
        self.vx = scene.velocity0[:, 0].copy()
        self.vy = scene.velocity0[:, 1].copy()
        self.om = np.zeros(n)
        self.fx = np.zeros(n)
        self.fy = np.zeros(n)
        self.tq = np.zeros(n)
        self.state = scene.bond_state.copy()
        # candidates for contact: present particles short of a full set of six bonds
        self.is_cand = scene.present & (scene.coordination < 6)
        self.cand = np.zeros(n, np.int64)
        first = np.flatnonzero(self.is_cand)
        self.cand[: first.size] = first
        self.counts = np.array([first.size, -1, 0], np.int64)
        self.ref_x = self.x.copy()
        self.ref_y = self.y.copy()
        cap = 4 * first.size + 64
        self.pair_i = np.zeros(cap, np.int64)
        self.pair_j = np.zeros(cap, np.int64)
        self.pair_ft = np.zeros(cap)
        self.acc = np.zeros(N_ACC)
        n_chunks = scene.chunk_rows.size - 1
        self.chunk_fracture = np.zeros(n_chunks)
        self.chunk_breaks = np.zeros(n_chunks, np.int64)
        self.time = 0.0
        self.step = 0
        i = lat.bond_i
        self.target_bond = (self.state == 1) & scene.is_target[i] & scene.is_target[lat.bond_j]
        self.n_target_bonds0 = int(np.count_nonzero(self.target_bond))
        self.n_bonds0 = int(np.count_nonzero(self.state == 1))

    @property
    def skin(self) -> float:
        return float(self.scene.case["numerics"]["contact_skin"]) * self.scene.springs.d

    def _particle_args(self) -> tuple:
        """(x, y, theta, v_x, v_y, omega, f_x, f_y, tau), in the kernels' order."""
        return (self.x, self.y, self.th, self.vx, self.vy, self.om, self.fx, self.fy, self.tq)

    def _lattice_args(self):
        lat = self.scene.lattice
        return (
            lat.row_start,
            lat.n_rows,
            lat.n_cols,
            self.scene.chunk_rows,
            lat.bond_j,
            lat.bond_image,
            self.state,
            self.scene.bond_energy_limit,
        )

    def recompute_forces(self) -> None:
        """Forces of the present state (the start of a run, or after editing the state)."""
        _, _, integ = _kernels()
        sc, sp = self.scene, self.scene.springs
        lat = sc.lattice
        if sc.contacts:
            self.pair_i, self.pair_j, self.pair_ft = integ.rebuild_pairs(
                self.cand,
                self.counts,
                self.x,
                self.y,
                lat.width,
                sp.d + self.skin,
                lat.bond_j,
                self.state,
                self.pair_i,
                self.pair_j,
                self.pair_ft,
                self.ref_x,
                self.ref_y,
            )
        integ.recompute_forces(
            *self._particle_args(),
            *self._lattice_args(),
            self.counts,
            self.pair_i,
            self.pair_j,
            self.pair_ft,
            sc.rear_idx,
            sp.k_n,
            sp.k_s,
            sp.d,
            lat.width,
            sc.gamma,
            sc.rotation,
            sc.contacts,
            sc.material.friction_coefficient,
            sc.friction_velocity,
            sp.mass,
            sc.dt,
            sc.rear_impedance,
        )
        if sc.piston_idx.size:
            self.acc[7] = -float(self.fx[sc.piston_idx].sum())

    def advance(self, n_steps: int) -> None:
        _, _, integ = _kernels()
        sc, sp = self.scene, self.scene.springs
        lat = sc.lattice
        self.pair_i, self.pair_j, self.pair_ft = integ.advance(
            n_steps,
            sc.dt,
            *self._particle_args(),
            sc.inv_mass,
            *self._lattice_args(),
            self.is_cand,
            self.cand,
            self.counts,
            self.ref_x,
            self.ref_y,
            self.pair_i,
            self.pair_j,
            self.pair_ft,
            sc.piston_idx,
            sc.rear_idx,
            self.acc,
            self.chunk_fracture,
            self.chunk_breaks,
            sp.k_n,
            sp.k_s,
            sp.d,
            sp.mass,
            sp.inertia,
            lat.width,
            sc.gamma,
            sc.rotation,
            sc.fracture,
            sc.contacts,
            sc.material.friction_coefficient,
            sc.friction_velocity,
            self.skin,
            sc.rear_impedance,
            sc.case["drive"]["velocity"],
        )
        self.step += n_steps
        self.time = self.step * sc.dt

    # -- diagnostics ----------------------------------------------------------------------
    def kinetic_energy(self) -> float:
        _, _, integ = _kernels()
        sp = self.scene.springs
        return float(
            integ.kinetic_energy(
                self.vx, self.vy, self.om, sp.mass, sp.inertia, self.scene.rotation
            )
        )

    def _bond_args(self) -> tuple:
        """(bond_j, bond_image, state, x, y, theta, k_n, k_s, d, width, rotation) for the
        scalar bond kernels (energy, virial)."""
        sc, sp = self.scene, self.scene.springs
        lat = sc.lattice
        return (
            lat.bond_j,
            lat.bond_image,
            self.state,
            self.x,
            self.y,
            self.th,
            sp.k_n,
            sp.k_s,
            sp.d,
            lat.width,
            sc.rotation,
        )

    def strain_energy(self) -> float:
        """Bonds and contacts (the contact part as of the last force evaluation)."""
        bonds, _, _ = _kernels()
        u = bonds.bond_energy(*self._bond_args())
        return float(u + self.acc[6])

    def probe_stress(self, probes) -> np.ndarray:
        bonds, contacts, _ = _kernels()
        sc, sp = self.scene, self.scene.springs
        lat = sc.lattice
        out = np.zeros(probes.depth.size)
        for q in range(probes.depth.size):
            out[q] = bonds.bond_virial_xx(probes.bonds[q], probes.weights[q], *self._bond_args())
        if sc.contacts and self.counts[1] > 0:
            out += contacts.contact_virial_xx(
                self.counts[1],
                self.pair_i,
                self.pair_j,
                self.pair_ft,
                probes.slab,
                probes.depth.size,
                self.x,
                self.y,
                sp.k_n,
                sp.d,
                lat.width,
            )
        n_members = np.array([m.size for m in probes.members])
        return -out / (probes.area * n_members)

    def damage_fraction(self) -> float:
        if self.n_target_bonds0 == 0:
            return 0.0
        broken = np.count_nonzero((self.state != 1) & self.target_bond)
        return broken / self.n_target_bonds0

    def energies(self) -> dict[str, float]:
        a = self.acc
        return {
            "kinetic_energy": self.kinetic_energy(),
            "strain_energy": self.strain_energy(),
            "fracture_energy": float(a[0]),
            "friction_energy": float(a[1]),
            "damping_energy": float(a[2]),
            "absorbed_energy": float(a[3]),
            "drive_work": float(a[4]),
        }

    # -- the run --------------------------------------------------------------------------
    def run(
        self, progress: Callable[[float], None] | None = None, energy_tolerance: float | None = None
    ) -> dict[str, Any]:
        """Run to the scene's end time; returns the arrays for the dataset."""
        import numba

        sc = self.scene
        if self.threads:
            numba.set_num_threads(min(self.threads, numba.config.NUMBA_NUM_THREADS))
        t_start = _time.perf_counter()
        if energy_tolerance is None:
            energy_tolerance = sc.case["numerics"]["energy_tolerance"]
        n_probes = sc.case["outputs"]["n_probes"]
        probes = make_probes(sc, n_probes) if n_probes > 0 else None
        steps_per_out = max(1, round(sc.output_interval / sc.dt))
        n_steps = math.ceil(sc.end_time / sc.dt - 1e-9)
        n_out = n_steps // steps_per_out + 1
        rec: dict[str, list] = {
            k: []
            for k in (
                "time",
                "free_surface_velocity",
                "kinetic_energy",
                "strain_energy",
                "fracture_energy",
                "friction_energy",
                "damping_energy",
                "absorbed_energy",
                "drive_work",
                "energy_error",
                "damage_fraction",
            )
        }
        pv, ps = [], []
        self.recompute_forces()
        e0 = None
        e_scale = 0.0
        loop_time = 0.0
        for k in range(n_out):
            if k > 0:
                t0 = _time.perf_counter()
                self.advance(steps_per_out)
                loop_time += _time.perf_counter() - t0
            en = self.energies()
            total = (
                en["kinetic_energy"]
                + en["strain_energy"]
                + en["fracture_energy"]
                + en["friction_energy"]
                + en["damping_energy"]
                + en["absorbed_energy"]
            )
            if e0 is None:
                e0 = total
            e_scale = max(e_scale, e0 + en["drive_work"], 1e-300)
            err = abs(total - e0 - en["drive_work"]) / e_scale
            rec["time"].append(self.time)
            rec["free_surface_velocity"].append(free_surface_velocity(self.vx, sc.rear_idx))
            for key, value in en.items():
                rec[key].append(value)
            rec["energy_error"].append(err)
            rec["damage_fraction"].append(self.damage_fraction())
            if probes is not None:
                pv.append(probe_velocity(self.vx, probes))
                ps.append(self.probe_stress(probes))
            self.check_validity(err, energy_tolerance)
            if progress is not None:
                progress(self.time / sc.end_time)
        data = {k: np.array(v) for k, v in rec.items() if k != "time"}
        coords = {"time": np.array(rec["time"])}
        if probes is not None:
            data["probe_velocity"] = np.array(pv).T
            data["probe_stress"] = np.array(ps).T
            coords["probe"] = probes.depth
        self._final_diagnostics(data, coords)
        du, sigma = pullback(
            coords["time"], data["free_surface_velocity"], sc.material.density * sc.springs.c_l
        )
        wall = _time.perf_counter() - t_start
        steps_done = self.step
        data.update(
            {
                "wall_time": wall,
                "loop_time": loop_time,
                "compile_time": _COMPILE_TIME[0] if _COMPILE_TIME else float("nan"),
                "n_particles": int(np.count_nonzero(sc.present)),
                "n_bonds": self.n_bonds0,
                "n_steps": steps_done,
                "particle_steps_per_second": sc.n_particles * steps_done / max(loop_time, 1e-12),
                "time_step": sc.dt,
                "max_time_step_factor": sc.max_time_step_factor,
                "sample_length": sc.length,
                "flyer_thickness": sc.flyer_length,
                "longitudinal_wave_speed": sc.springs.c_l,
                "shear_wave_speed": sc.springs.c_s,
                "n_contact_rebuilds": int(self.counts[2]),
                "pullback_velocity": du,
                "spall_strength": sigma,
                "max_energy_error": float(np.max(data["energy_error"])),
            }
        )
        return {"data": data, "coords": coords}

    def _final_diagnostics(self, data: dict, coords: dict) -> None:
        """Damage profile, shielding, void collapse and the damage map, at the end."""
        sc = self.scene
        lat = sc.lattice
        out = sc.case["outputs"]
        h = ROW_SPACING * lat.d
        first = -lat.row_start * lat.n_cols  # lattice index of target site 0
        broken = self.state != 1
        edges = slab_edges(sc.n_target_rows, out["bin_rows"], h, sc.length)
        # per row of the whole lattice (flyer rows first), then the target's rows alone
        initial = bonds_per_row(self.target_bond, lat.n_rows, lat.n_cols)
        gone = bonds_per_row(self.target_bond & broken, lat.n_rows, lat.n_cols)
        first_row = -lat.row_start
        profile = damage_profile(initial[first_row:], gone[first_row:], out["bin_rows"])
        coords["depth"] = 0.5 * (edges[:-1] + edges[1:])
        data["damage_profile"] = profile
        damaged, shielded = contiguous_depths(profile, edges, out["severe_damage"])
        data["damaged_depth"] = damaged
        data["shielded_depth"] = shielded
        pd = particle_damage(lat.n_particles, lat.bond_i, lat.bond_j, self.target_bond, broken)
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
            a = polygon_areas(self.x, self.y, rim, voids.rim_start, lat.width)
            ratio = a / a0
            collapsed = ratio < out["collapse_ratio"]
            coords["void"] = np.arange(n_voids)
            data["void_area_ratio"] = ratio
            data["void_depth"] = voids.centre_x
            data["void_size"] = voids.diameter
            data["void_collapse_profile"] = void_collapse_profile(voids.centre_x, collapsed, edges)
            data["collapsed_void_fraction"] = float(np.mean(collapsed))
        else:
            data["void_collapse_profile"] = np.full(profile.size, np.nan)
            data["collapsed_void_fraction"] = float("nan")

    def check_validity(self, energy_error: float, tolerance: float) -> None:
        """Stop with a ModelValidityError where the numbers no longer mean anything."""
        sc = self.scene
        d = sc.springs.d
        if not (
            np.all(np.isfinite(self.x))
            and np.all(np.isfinite(self.vx))
            and np.all(np.isfinite(self.y))
            and np.all(np.isfinite(self.vy))
        ):
            raise ModelValidityError(
                "non_finite",
                "positions or velocities became NaN or infinite; the time step "
                "is too large for the forces reached (lower numerics.time_step_factor) or the "
                "drive is far beyond what the lattice can carry",
                self.time,
            )
        if energy_error > tolerance:
            raise ModelValidityError(
                "energy_error",
                f"the energy error reached {energy_error:.3g}, above "
                f"numerics.energy_tolerance = {tolerance:g}; lower numerics.time_step_factor, "
                "or lower the impact velocity",
                self.time,
            )
        overlap = self.min_separation()
        if overlap < 0.5 * d:
            raise ModelValidityError(
                "interpenetration",
                f"two particles came within {overlap / d:.2f} d of each "
                "other (more than half a diameter of overlap): the impact velocity is beyond "
                "the lattice's compressibility. Lower drive.velocity.",
                self.time,
            )

    def min_separation(self) -> float:
        """Smallest centre distance over intact bonds and contact pairs (m)."""
        _, contacts, _ = _kernels()
        sc = self.scene
        lat = sc.lattice
        return float(
            contacts.min_separation(
                lat.bond_j,
                lat.bond_image,
                self.state,
                self.x,
                self.y,
                lat.width,
                int(self.counts[1]),
                self.pair_i,
                self.pair_j,
            )
        )


def run_case(
    case: Mapping[str, Any],
    threads: int | None = None,
    progress: Callable[[float], None] | None = None,
) -> dict[str, Any]:
    """Run one case; returns its outputs as plain numpy: {"data", "coords", "case", "attrs"}.

    ``simulate`` makes the Dataset of it; a study's workers return it as it is (no xarray to
    import in each worker process, and a cheaper trip back to the client).
    """
    t0 = _time.perf_counter()
    resolved = resolve_case(case)
    scene = build_scene(resolved)
    warm_up()
    out = Simulation(scene, threads=threads).run(progress=progress)
    out["data"]["wall_time"] = _time.perf_counter() - t0
    out["case"] = resolved
    out["attrs"] = {
        "lsmstudy_version": __version__,
        "rotation": "true" if scene.rotation else "false",
        "contacts": "true" if scene.contacts else "false",
        "time_step_factor": scene.time_step_factor,
        "end_time": scene.end_time,
        "output_interval": scene.output_interval,
        "status": "ok",
    }
    return out


def simulate(
    case: Mapping[str, Any],
    threads: int | None = None,
    progress: Callable[[float], None] | None = None,
):
    """Run one case and return its xarray Dataset (see README for the case's keys)."""
    from .dataset import make_dataset

    out = run_case(case, threads=threads, progress=progress)
    return make_dataset(out["data"], out["coords"], out["case"], out["attrs"])
