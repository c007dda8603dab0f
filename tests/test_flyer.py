"""A flyer of another material (``drive.material``; issue 10 item 2, MODEL.md section 6).

The flyer continues the target's lattice with its own mass and springs: its density and
longitudinal wave speed are exact, where the lattice cannot hold its Poisson's ratio the shear
stiffness is given up (and recorded), it is elastic, and it meets the target through a contact
of the two half-springs in series. Checked against the elastic impedance match
``u = v Z_f / (Z_f + Z_t)``, the flyer's own transit time, the energy ledger and the stability
limit of the two lattices and their interface.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from helpers import D, energy_growth

import lsmstudy
from lsmstudy.kernels.integrate import kinetic_energy
from lsmstudy.kernels.state import ACC_CONTACT, N_PAIRS
from lsmstudy.model.case import CaseError, resolve_case
from lsmstudy.model.clock import TimeStepError
from lsmstudy.model.flyer import interface_stiffness
from lsmstudy.model.materials import (
    PRESETS,
    longitudinal_modulus,
    matched_springs,
    springs,
)
from lsmstudy.model.scene import build_scene
from lsmstudy.model.stability import (
    _dynamical_matrices,
    flyer_time_step_factor,
    max_time_step_factor,
)
from lsmstudy.run.simulation import Simulation

ALUMINA = springs(PRESETS["alumina"], D)
V = 200.0


def impact(material=None, velocity=V, criterion="none", **drive):
    case = {
        "material": {"preset": "alumina"},
        "sample": {"length": 1.0e-3, "width": 0.1e-3, "particle_diameter": D},
        "drive": {"kind": "flyer", "velocity": velocity, "thickness": 0.3e-3, **drive},
        "fracture": {"criterion": criterion},
        "outputs": {"n_probes": 3},
    }
    if material is not None:
        case["drive"]["material"] = material
    return case


def long_wave_speed(spr: springs) -> float:
    """c_L of the lattice itself: omega / k of its fastest branch at a long wave along x."""
    n_k = 2000  # the grid's first point along b1 is a wave of 2000 spacings
    kt, _ = _dynamical_matrices(spr, True, n_k)
    w = np.sqrt(np.linalg.eigvalsh(kt[n_k]).max())  # (1, 0) of the n_k x n_k grid: along b2
    recip = 2 * math.pi / (spr.d * math.sqrt(3) / 2)  # |b| of the triangular lattice
    return w / (recip / n_k)


@pytest.mark.parametrize("name", ["aluminium", "copper", "steel", "tungsten"])
def test_a_metal_flyer_has_its_exact_density_and_wave_speed_and_says_what_it_gave_up(name):
    mat = PRESETS[name]
    spr, clamped = matched_springs(mat, D)
    nu = mat.poisson_ratio
    # the 3D uniaxial-strain modulus, written independently of the 2D map
    m_3d = mat.youngs_modulus * (1 - nu) / ((1 + nu) * (1 - 2 * nu))
    assert longitudinal_modulus(mat) == pytest.approx(m_3d, rel=1e-12)
    assert spr.mass == pytest.approx(mat.density * math.sqrt(3) / 2 * D * D, rel=1e-14)
    assert spr.c_l == pytest.approx(math.sqrt(m_3d / mat.density), rel=1e-12)
    # and the lattice's own long waves travel at it (not just the formula)
    assert long_wave_speed(spr) == pytest.approx(spr.c_l, rel=1e-5)
    # nu' = nu / (1 - nu) > 1/3 for every metal in plane strain: shear given up, k_s = 0
    assert nu / (1 - nu) > 1 / 3
    assert clamped and spr.k_s == 0.0 and spr.nu_eff == pytest.approx(1 / 3)
    with pytest.raises(lsmstudy.model.materials.MaterialError, match="nu' <= 1/3"):
        springs(mat, D)  # a target of it is still refused
    # plane stress holds nu' = nu where nu <= 1/3, so nothing is given up there
    if nu <= 1 / 3:
        exact, clamped = matched_springs(mat, D, "stress")
        assert not clamped and exact.k_s > 0
        assert exact == springs(mat, D, "stress")


def test_the_run_records_the_flyer_it_used():
    scene = build_scene(resolve_case(impact("steel")))
    used = scene.used()
    steel = PRESETS["steel"]
    assert used["drive.material"] == "steel"
    assert used["drive.density"] == steel.density
    assert used["drive.poisson_ratio"] == steel.poisson_ratio
    assert used["drive.lattice_poisson_ratio"] == pytest.approx(0.25)  # nu' = 1/3, plane strain
    assert used["drive.shear_stiffness_given_up"] == "true"
    assert used["drive.fracture"] == "none"
    z_f = steel.density * used["drive.longitudinal_wave_speed"]
    assert used["drive.impedance"] == pytest.approx(z_f, rel=1e-14)
    # the flyer's particles are the first n_flyer rows, with the flyer's mass
    n_f = scene.flyer_end
    assert n_f == round(0.3e-3 / (math.sqrt(3) / 2 * D)) * scene.lattice.n_cols
    assert np.all(scene.lattice.row[:n_f] < 0) and np.all(scene.lattice.row[n_f:] >= 0)
    assert np.allclose(1 / scene.inv_mass[:n_f], steel.density * math.sqrt(3) / 2 * D * D)
    assert np.all(np.isinf(scene.bond_energy_limit.reshape(3, -1)[:, :n_f]))
    # the default is the target's own flyer: nothing of this is there
    own = build_scene(resolve_case(impact()))
    assert own.flyer is None and own.flyer_end == 0 and "drive.material" not in own.used()


@pytest.fixture(scope="module")
def runs():
    return {m: lsmstudy.simulate(impact(m)) for m in (None, "aluminium", "tungsten")}


@pytest.mark.parametrize("name", ["aluminium", "tungsten"])
def test_the_free_surface_plateau_is_the_elastic_impedance_match(runs, name):
    ds = runs[name]
    t, f = ds.time.values, ds.free_surface_velocity.values
    mat = PRESETS[name]
    z_f = mat.density * ds.attrs["used.drive.longitudinal_wave_speed"]
    z_t = 3900.0 * float(ds.longitudinal_wave_speed)
    u = V * z_f / (z_f + z_t)
    # the flyer's density and c_L are exact, so is Z_f: the match itself, not the lattice's
    assert z_f == pytest.approx(mat.density * math.sqrt(longitudinal_modulus(mat) / mat.density))
    arrival = float(ds.sample_length) / float(ds.longitudinal_wave_speed)
    transit = 2 * float(ds.flyer_thickness) / ds.attrs["used.drive.longitudinal_wave_speed"]
    window = (t > arrival + 0.25 * transit) & (t < arrival + 0.85 * transit)
    plateau = np.median(f[window])
    assert plateau == pytest.approx(2 * u, rel=0.01)
    # a flyer of the target's own impedance would give v: far outside the tolerance
    assert abs(plateau - V) > 0.3 * V
    # the pulse lasts the flyer's own round trip 2 L_f / c_L,f (not the target's 2 L_f / c_L)
    # (the crossings of u interpolated between samples, which are d / c_L apart since issue 22)
    up = np.flatnonzero(f >= u)[0]
    down = up + np.flatnonzero(f[up:] < u)[0]
    t_up, t_down = (
        np.interp(u, f[[i - 1, i]][::s], t[[i - 1, i]][::s]) for i, s in ((up, 1), (down, -1))
    )
    assert t_down - t_up == pytest.approx(transit, rel=0.05)
    assert abs(transit - 2 * float(ds.flyer_thickness) / float(ds.longitudinal_wave_speed)) > (
        0.2 * transit
    )
    # inside the target, behind the front: the particle velocity u and the stress Z_t u
    depth = float(ds.probe.values[0])
    c_t = float(ds.longitudinal_wave_speed)
    inside = (t > depth / c_t + 0.25 * transit) & (t < depth / c_t + 0.85 * transit)
    pv = ds.probe_velocity.isel(probe=0).values
    ps = ds.probe_stress.isel(probe=0).values
    assert np.median(pv[inside]) == pytest.approx(u, rel=0.02)
    assert np.median(ps[inside]) == pytest.approx(z_t * u, rel=0.02)


def test_the_ledger_closes_with_two_masses(runs):
    for name in ("aluminium", "tungsten"):
        ds = runs[name]
        assert float(ds.max_energy_error) < 1e-3
        # at t = 0 all the energy is the flyer's kinetic energy, with the flyer's mass
        mat = PRESETS[name]
        n_f = round(0.3e-3 / (math.sqrt(3) / 2 * D)) * round(0.1e-3 / D)
        e0 = 0.5 * mat.density * math.sqrt(3) / 2 * D * D * n_f * V**2
        assert float(ds.kinetic_energy[0]) == pytest.approx(e0, rel=1e-12)


def test_kinetic_energy_sums_each_particle_with_its_mass():
    sim = Simulation(build_scene(resolve_case(impact("tungsten", criterion="griffith"))))
    assert sim.scene.rotation
    rng = np.random.default_rng(4)
    n = sim.vx.size
    sim.vx[:] = rng.standard_normal(n)
    sim.vy[:] = rng.standard_normal(n)
    sim.omega[:] = rng.standard_normal(n) * 1e5
    sc = sim.scene
    fe, ts, fs = sc.flyer_end, sc.springs, sc.flyer_springs
    mass = np.where(np.arange(n) < fe, fs.mass, ts.mass)
    inertia = np.where(np.arange(n) < fe, fs.inertia, ts.inertia)
    expected = 0.5 * np.sum(mass * (sim.vx**2 + sim.vy**2) + inertia * sim.omega**2)
    k = sim.constants
    assert kinetic_energy(sim.particles, k, True) == pytest.approx(expected, rel=1e-12)
    assert sim.kinetic_energy() == pytest.approx(expected, rel=1e-12)
    # the compiled sample (the recorder's) sums the same, chunk by chunk
    from lsmstudy.kernels.jit import call_literal
    from lsmstudy.kernels.sample import chunk_sums
    from lsmstudy.run.simulation import LITERAL

    sums = call_literal(
        chunk_sums,
        LITERAL,
        particles=sim.particles,
        slots=sim.slots,
        pairs=sim.contacts,
        consts=k,
        books=sim.books,
        target=sim.target_bond,
        rotation=True,
        damping=sim.damping,
    )
    assert sums[0] == pytest.approx(expected, rel=1e-12)
    # with the target's mass everywhere it would be far off: the check can fail
    wrong = 0.5 * np.sum(ts.mass * (sim.vx**2 + sim.vy**2) + ts.inertia * sim.omega**2)
    assert abs(wrong - expected) > 0.1 * expected


def test_a_flyer_target_contact_has_the_two_half_springs_in_series():
    sim = Simulation(build_scene(resolve_case(impact("tungsten"))))
    sc = sim.scene
    k_w, k_a = sc.flyer_springs.k_n, sc.springs.k_n
    assert sc.interface_stiffness == pytest.approx(2 * k_w * k_a / (k_w + k_a), rel=1e-14)
    assert interface_stiffness(k_a, k_a) == pytest.approx(k_a, rel=1e-14)
    # push the flyer's front row into the target and compare the contact energy
    front = np.flatnonzero(sc.lattice.row == -1)
    sim.x[front] += 0.02 * D
    sim.recompute_forces()  # rebuilds the pair list, then the forces and the contact energy
    con = sim.contacts
    m = int(con.counts[N_PAIRS])
    i, j = con.pair_i[:m], con.pair_j[:m]
    rx = sim.x[j] - sim.x[i]
    ry = sim.y[j] - sim.y[i]
    ry -= sc.lattice.width * np.rint(ry / sc.lattice.width)
    gap = np.hypot(rx, ry) - D
    across = (i < sc.flyer_end) != (j < sc.flyer_end)
    touch = gap < 0
    assert np.count_nonzero(touch & across) >= 2 * front.size  # two target disks each
    expected = 0.5 * sc.interface_stiffness * np.sum(gap[touch & across] ** 2)
    expected += 0.5 * k_a * np.sum(gap[touch & ~across] ** 2)
    assert sim.books.acc[ACC_CONTACT] == pytest.approx(expected, rel=1e-12)


def test_an_elastic_flyer_does_not_break_where_the_target_does():
    case = {
        **impact("tungsten", velocity=1000.0, criterion="griffith"),
        "sample": {"length": 0.3e-3, "width": 0.05e-3, "particle_diameter": D},
        "numerics": {"end_time": 60e-9},
    }
    sim = Simulation(build_scene(resolve_case(case)))
    sim.run()
    n, fe = sim.vx.size, sim.scene.flyer_end
    state = sim.slots.state.reshape(3, n)
    exists = sim.scene.lattice.bond_exists.reshape(3, n)
    target = exists[:, fe:] & (sim.scene.lattice.row[fe:] < sim.scene.n_target_rows - 1)
    assert np.count_nonzero(state[:, fe:][target] != 1) > 0.05 * np.count_nonzero(target)
    # every bond inside the flyer is intact at the end (the slots into the target never were)
    inside = exists[:, :fe] & (sim.scene.lattice.row[:fe] < -1)
    assert inside.any() and np.all(state[:, :fe][inside] == 1)


def test_refusals_name_the_key():
    with pytest.raises(CaseError, match=r"drive\.material: 'stel' is not one of.*'steel'"):
        resolve_case(impact("stel"))
    with pytest.raises(CaseError, match=r"drive\.material: a piston has no material"):
        resolve_case({"drive": {"kind": "piston", "material": "steel"}})
    with pytest.raises(CaseError, match=r"drive\.density: a piston has no material"):
        resolve_case({"drive": {"kind": "piston", "density": 8000.0}})
    with pytest.raises(CaseError, match=r"material\.preset: 'copper' is a metal"):
        resolve_case({"material": {"preset": "copper"}})


def test_the_time_step_limit_covers_the_flyer_lattice_and_the_interface():
    # the target's own material: the strip of two lattices adds no faster mode
    c, which = flyer_time_step_factor(ALUMINA, ALUMINA, ALUMINA.k_n)
    assert (c, which) == (max_time_step_factor(ALUMINA), "target")
    # boron carbide (c_L 13.9 km/s) on alumina (10.4 km/s): its lattice sets the limit
    b4c, _ = matched_springs(PRESETS["boron_carbide"], D)
    k_if = interface_stiffness(b4c.k_n, ALUMINA.k_n)
    for rotation in (True, False):
        c, which = flyer_time_step_factor(ALUMINA, b4c, k_if, rotation)
        assert which == "flyer"
        bulk = max_time_step_factor(b4c, rotation) * ALUMINA.c_l / b4c.c_l
        assert c == pytest.approx(bulk, rel=1e-12)
    # (the scene below has rotation off: y-uniform and elastic)
    assert build_scene(resolve_case(impact("boron_carbide"))).flyer.material.name == (
        "boron_carbide"
    )
    case = resolve_case(impact("boron_carbide"))
    case["numerics"]["time_step_factor"] = 0.7
    # c above is the undamped limit; the damped default lowers it (test_dynamics checks that)
    case["numerics"]["damping_ratio"] = 0.0
    with pytest.raises(TimeStepError, match=rf"above the stability limit {c:.4f} of the flyer"):
        build_scene(case)
    # and the limit is real: energy stays bounded just below it and grows just above it
    assert thermal_growth(0.98 * c) < 2.0
    assert thermal_growth(1.03 * c) > 1e3


def thermal_growth(factor: float, case=None) -> float:
    """Energy growth of a thermalised scene at dt = factor d / c_L (default: a boron-carbide
    flyer on alumina)."""
    if case is None:
        case = resolve_case(
            {
                **impact("boron_carbide"),
                # 12 columns: the zone corner, where the fastest mode is, is on the grid (3 | 12)
                "sample": {"length": 0.15e-3, "width": 0.12e-3, "particle_diameter": D},
                "drive": {"velocity": V, "thickness": 0.15e-3, "material": "boron_carbide"},
                "numerics": {"damping_ratio": 0.0},  # the limit measured is the undamped one
            }
        )
    scene = build_scene(case)
    scene = dataclasses.replace(scene, dt=factor * D / scene.springs.c_l)  # bypass the guard
    sim = Simulation(scene)
    rng = np.random.default_rng(3)
    n = sim.vx.size
    sim.vx[:] = 1e-3 * rng.standard_normal(n)
    sim.vy[:] = 1e-3 * rng.standard_normal(n)
    return energy_growth(sim, 40)


def test_the_interface_adds_no_faster_mode_and_the_strip_would_see_one():
    # the series half-springs keep every flyer-target strip within the bulk lattices' limits,
    # for every preset flyer and for extreme custom ones (100x stiffer and denser, nu = 0)
    custom = [(100.0, 100.0, 0.22), (100.0, 100.0, 0.0), (30.0, 30.0, -0.5), (3.0, 1.0, 0.22)]
    flyers = [matched_springs(PRESETS[m], D)[0] for m in PRESETS] + [
        matched_springs(
            dataclasses.replace(
                PRESETS["alumina"], youngs_modulus=370e9 * e, density=3900 * r, poisson_ratio=nu
            ),
            D,
        )[0]
        for e, r, nu in custom
    ]
    for fs in flyers:
        for rotation in (True, False):
            _, which = flyer_time_step_factor(
                ALUMINA, fs, interface_stiffness(fs.k_n, ALUMINA.k_n), rotation
            )
            assert which != "interface"
    # a contact stiffer than the series rule (k_f + k_t on a flyer 100 times stiffer and
    # denser than the target) makes a fast interface mode, and the strip finds it: the strip
    # is what would catch an interface the bulk limits miss
    heavy = matched_springs(
        dataclasses.replace(PRESETS["alumina"], youngs_modulus=370e11, density=3900.0 * 100), D
    )[0]
    for rotation in (True, False):
        c, which = flyer_time_step_factor(ALUMINA, heavy, heavy.k_n + ALUMINA.k_n, rotation)
        assert which == "interface" and c < 0.3


def test_a_case_id_leaves_out_the_new_drive_keys_at_their_defaults():
    import hashlib
    import json

    from lsmstudy.model.case import SCHEMA
    from lsmstudy.study.spec import MODEL_VERSION, case_id

    resolved = resolve_case(impact())
    before = json.loads(json.dumps(resolved))
    for k in ("material", "density", "youngs_modulus", "poisson_ratio"):
        assert SCHEMA["drive"][k].neutral
        del before["drive"][k]  # the case as it was resolved before these keys existed
    # (and the keys of other sections added since, also at their defaults)
    for section, params in SCHEMA.items():
        for k, p in params.items():
            if section != "drive" and p.neutral and before[section].get(k, None) == p.default:
                del before[section][k]
    blob = json.dumps({"model": MODEL_VERSION, "case": before}, sort_keys=True)
    assert case_id(resolved) == hashlib.sha256(blob.encode()).hexdigest()[:12]
    # a flyer of another material is another case
    assert case_id(resolve_case(impact("steel"))) != case_id(resolved)
    assert case_id(resolve_case(impact(None, density=8000.0))) != case_id(resolved)


def test_the_same_constants_through_the_flyer_branches_give_the_same_run():
    # drive.material = "alumina" takes every per-row and per-pair branch with constants equal
    # to the target's: a porous, rotating, damped run is the same to the bit as the default
    # (where the default's flyer breaks none of its bonds)
    def case(material):
        c = impact(material, criterion="griffith")
        c["drive"]["velocity"] = 150.0  # the default's flyer breaks none of its bonds
        c["sample"] = {"length": 0.3e-3, "width": 0.1e-3, "particle_diameter": D}
        c["voids"] = {"porosity": 0.1, "diameter": 30e-6}
        c["numerics"] = {"damping_ratio": 0.1, "end_time": 80e-9}
        return c

    own, other = lsmstudy.simulate(case(None)), lsmstudy.simulate(case("alumina"))
    assert float(own.damage_fraction.values[-1]) > 0
    # the kinetic energy is summed in two parts (the flyer's particles apart) and may differ in
    # the last bit, with what is computed from it; the trajectory itself may not
    rounded = {"kinetic_energy", "energy_error", "max_energy_error"}
    for name in own.data_vars:
        if name in ("wall_time", "loop_time", "compile_time", "particle_steps_per_second"):
            continue
        a, b = own[name].values, other[name].values
        if name in rounded:
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15, err_msg=name)
        else:
            np.testing.assert_array_equal(a, b, err_msg=name)


def test_a_damped_rotating_clamped_flyer_closes_the_ledger():
    c = impact("steel", velocity=600.0, criterion="griffith")
    c["sample"] = {"length": 0.3e-3, "width": 0.1e-3, "particle_diameter": D}
    c["voids"] = {"porosity": 0.1, "diameter": 30e-6}
    c["numerics"] = {"damping_ratio": 0.1, "end_time": 100e-9}
    ds = lsmstudy.simulate(c)
    a = ds.attrs
    assert a["used.numerics.rotation"] == "true" and a["used.drive.shear_stiffness_given_up"]
    fs = matched_springs(PRESETS["steel"], D)[0]
    assert a["used.drive.damping_coefficient"] == pytest.approx(
        2 * 0.1 * math.sqrt(fs.k_n * fs.mass / 2), rel=1e-12
    )
    assert float(ds.damping_energy.values[-1]) > 0 and float(ds.damage_fraction.values[-1]) > 0
    assert float(ds.max_energy_error) < 2e-3


def test_each_contact_and_the_guard_use_the_constants_of_their_particles():
    from lsmstudy.kernels.contacts import flyer_pairs, friction_cap, pair_springs
    from lsmstudy.kernels.integrate import state_energy

    sim = Simulation(build_scene(resolve_case(impact("tungsten", criterion="griffith"))))
    k = sim.constants
    fe = k.flyer_end
    fl = flyer_pairs(k)
    cap_t = friction_cap(k.mass, k.dt)
    # target-target, flyer-flyer, flyer-target (either order)
    assert pair_springs(fe, fe + 1, k.k_n, cap_t, fl) == (k.k_n, cap_t)
    assert pair_springs(0, 1, k.k_n, cap_t, fl) == (k.flyer_k_n, friction_cap(k.flyer_mass, k.dt))
    light = friction_cap(min(k.mass, k.flyer_mass), k.dt)
    assert pair_springs(fe - 1, fe, k.k_n, cap_t, fl) == (k.interface_k_n, light)
    assert pair_springs(fe, fe - 1, k.k_n, cap_t, fl) == (k.interface_k_n, light)
    assert light == cap_t  # tungsten is the heavier: the target's particle sets the cap
    # the energy guard's pass: each particle's mass and each slot's springs
    rng = np.random.default_rng(5)
    n = sim.vx.size
    sim.vx[:] = rng.standard_normal(n)
    sim.x[:] += 1e-8 * rng.standard_normal(n)
    expected = sim.kinetic_energy() + sim.strain_energy() - sim.books.acc[ACC_CONTACT]
    got = state_energy(sim.particles, sim.slots, k, sim.scene.rotation)
    assert got == pytest.approx(expected, rel=1e-12)
    # and the flyer's strain is there with its own springs: with the target's it would differ
    wrong = k._replace(flyer_k_n=k.k_n, flyer_k_s=k.k_s)
    assert abs(state_energy(sim.particles, sim.slots, wrong, True) - got) > 1e-3 * got
