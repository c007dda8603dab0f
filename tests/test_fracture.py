"""The bond-breaking criterion (MODEL.md section 4) and friction (section 5)."""

import math

import numpy as np
import pytest
from helpers import ALUMINA, D, bond_kernel, custom_simulation

from lsmstudy.model.lattice import triangular_lattice


def break_bonds(lat, x, y, th, spr, e_break, state=None):
    """One fracturing force evaluation; returns (state after, fracture energy booked)."""
    return bond_kernel(lat, x, y, th, spr, True, state, e_break)[3:]


def griffith(spr):
    return ALUMINA.fracture_energy * spr.d / 2


def test_uniaxial_strain_breaks_the_oblique_bonds_between_095_and_105_eps_star(
    alumina_springs,
):
    """Uniaxial compression along x: the +-30 deg bonds fail in shear at eps*, none below."""
    s = alumina_springs
    e_b = griffith(s)
    eps_star = math.sqrt(2 * e_b / s.k_s) / (0.433 * D)
    assert eps_star == pytest.approx(0.0207, rel=0.01)  # MODEL.md section 4, alumina, 10 um
    lat = triangular_lattice(0, 12, 8, D)
    oblique = lat.bond_exists & (np.repeat([0, 1, 1], lat.n_particles) == 1)
    along_y = lat.bond_exists & ~oblique
    th = np.zeros(lat.n_particles)
    state, frac = break_bonds(lat, lat.x * (1 - 0.95 * eps_star), lat.y, th, s, e_b)
    assert np.all(state[lat.bond_exists] == 1) and frac == 0.0
    state, frac = break_bonds(lat, lat.x * (1 - 1.05 * eps_star), lat.y, th, s, e_b)
    assert np.all(state[oblique] == 2)  # every +-30 deg bond broke, in this very call
    assert np.all(state[along_y] == 1)  # the 90 deg bonds carry no strain
    # what was booked is the shear energy of the broken bonds (normal part compressed):
    # delta_s = d psi with psi the exact finite-strain turn of the bond
    eps = 1.05 * eps_star
    ds = D * (math.atan2(0.5, math.sqrt(3) / 2 * (1 - eps)) - math.pi / 6)
    assert ds == pytest.approx(eps * D * 0.433, rel=0.04)  # the small-strain estimate
    assert frac == pytest.approx(np.count_nonzero(oblique) * 0.5 * s.k_s * ds**2, rel=1e-9)


def one_bond(spr):
    """Two sites joined by one +90 deg bond (slot 0 of site 0), nothing else intact."""
    lat = triangular_lattice(0, 2, 3, D, periodic=False)
    state = np.zeros(lat.n_slots, np.uint8)
    state[0] = 1
    assert lat.bond_j[0] == 1
    return lat, state


@pytest.mark.parametrize("mode", ["tension", "shear"])
def test_a_single_bond_breaks_exactly_at_its_energy(alumina_springs, mode):
    s = alumina_springs
    e_b = griffith(s)
    lat, state = one_bond(s)

    def load(f):
        x, y, th = lat.x.copy(), lat.y.copy(), np.zeros(lat.n_particles)
        if mode == "tension":  # along the bond (+y): 1/2 k_n dn^2
            y[1] += f * math.sqrt(2 * e_b / s.k_n)
        else:  # both disks turned, centres fixed: delta_s = -d theta, 1/2 k_s delta_s^2
            th[:2] = f * math.sqrt(2 * e_b / s.k_s) / D
        return break_bonds(lat, x, y, th, s, e_b, state)

    after, frac = load(1 - 1e-7)
    assert after[0] == 1 and frac == 0.0
    after, frac = load(1 + 1e-7)
    assert after[0] == 2
    assert frac == pytest.approx(e_b, rel=1e-6)


def test_a_single_bond_never_breaks_in_compression(alumina_springs):
    s = alumina_springs
    e_b = griffith(s)
    lat, state = one_bond(s)
    y = lat.y.copy()
    y[1] -= 3 * math.sqrt(2 * e_b / s.k_n)  # 9 E_b of compressive normal energy
    after, frac = break_bonds(lat, lat.x, y, np.zeros(lat.n_particles), s, e_b, state)
    assert after[0] == 1 and frac == 0.0


def grazing_pair(mu, v=40.0):
    """Two free disks meeting off-centre, so that the contact slides."""
    lat = triangular_lattice(0, 2, 1, D, periodic=False)
    lat.x[:] = [0.0, 1.02 * D]
    lat.y[:] = [0.0, 0.5 * D]
    vel = np.array([[v, 0.0], [-v, 0.0]])
    case = {"material": {"preset": "alumina", "friction_coefficient": mu}}
    return custom_simulation(
        lat,
        vel,
        case=case,
        contacts=True,
        bond_state=np.zeros(lat.n_slots, np.uint8),
        friction_velocity=0.5,
    )


def total_kinetic(sim):
    return sim.kinetic_energy()


def test_friction_never_adds_energy_and_books_what_it_takes():
    free = grazing_pair(0.0)
    rub = grazing_pair(0.3)
    e0 = total_kinetic(rub)
    for sim in (free, rub):
        sim.recompute_forces()
    history = []
    for _ in range(80):
        for sim in (free, rub):
            sim.advance(10)
        history.append(rub.acc[1])
        k_rub = total_kinetic(rub) + rub.strain_energy()
        assert k_rub <= e0 * (1 + 1e-9)  # never above the initial energy
    history = np.array(history)
    assert np.all(np.diff(history) >= 0) and history[-1] > 0  # dissipation only grows
    d_free = free.x[1] - free.x[0]
    assert math.hypot(d_free, free.y[1] - free.y[0]) > D  # both apart again
    assert math.hypot(rub.x[1] - rub.x[0], rub.y[1] - rub.y[0]) > D
    k_free, k_rub = total_kinetic(free), total_kinetic(rub)
    assert k_free == pytest.approx(e0, rel=1e-3)  # frictionless: elastic
    assert k_rub < 0.999 * e0  # friction took energy...
    assert e0 - k_rub == pytest.approx(rub.acc[1], rel=1e-2)  # ...and booked what it took
    assert np.abs(rub.omega).max() > 0  # and set the disks turning


def scene_of(**sections):
    from lsmstudy.model.case import resolve_case
    from lsmstudy.model.scene import build_scene

    case = {
        "sample": {"length": 0.2e-3, "width": 0.1e-3, "particle_diameter": D},
        "outputs": {"n_probes": 3},  # the default 9 would overlap in 0.2 mm (refused)
    }
    case.update(sections)
    return build_scene(resolve_case(case))


def test_bond_energy_of_each_criterion(alumina_springs):
    s = alumina_springs
    intact = lambda sc: sc.bond_energy_limit[sc.bond_state == 1]  # noqa: E731
    np.testing.assert_allclose(intact(scene_of()), ALUMINA.fracture_energy * D / 2, rtol=1e-15)
    sc = scene_of(fracture={"criterion": "strain", "critical_strain": 0.004})
    np.testing.assert_allclose(intact(sc), 0.5 * s.k_n * (0.004 * D) ** 2, rtol=1e-15)
    assert np.all(np.isinf(intact(scene_of(fracture={"criterion": "none"}))))
    # the strain criterion breaks a bond in tension at eps_c exactly
    lat, state = one_bond(s)
    e_b = 0.5 * s.k_n * (0.004 * D) ** 2
    for f, expect in ((1 - 1e-7, 1), (1 + 1e-7, 2)):
        y = lat.y.copy()
        y[1] += f * 0.004 * D
        after, _ = break_bonds(lat, lat.x, y, np.zeros(lat.n_particles), s, e_b, state)
        assert after[0] == expect


def test_pullback_and_spall_strength_from_the_free_surface_record():
    from lsmstudy.run.diagnostics import pullback

    t = np.linspace(0, 1e-6, 201)
    rise = np.clip(t / 1e-7, 0, 1) * 100.0
    ringing = 8.0 * np.sin(2 * np.pi * t / 2e-8) * (t > 1e-7)  # overshoot is not the peak
    dip = 30.0 * np.exp(-(((t - 5e-7) / 5e-8) ** 2))
    rho_cl, plateau = 3900 * 10_000.0, 6e-7
    du, sigma, why = pullback(t, rise - dip + ringing, rho_cl, plateau, True)
    assert why == "spall"
    # from the plateau's median (100: the ringing's peaks are not the plateau) to the lowest
    # point before the rebound: the dip plus the ringing's trough there
    assert du == pytest.approx(30.0 + 8.0, abs=1.0)
    # ringing alone, however long it goes on, is no pullback
    ring = pullback(t, rise + ringing, rho_cl, plateau, True)
    assert math.isnan(ring[0]) and "ringing" in ring[2]
    assert sigma == pytest.approx(rho_cl * du / 2, rel=1e-12)  # rho c_L du / 2
    flat = pullback(t, rise, rho_cl, plateau, True)  # no rebound: NaN, and why
    assert math.isnan(flat[0]) and math.isnan(flat[1]) and "no pullback" in flat[2]
    unbroken = pullback(t, rise - dip, rho_cl, plateau, False)  # a rebound but no spall plane
    assert math.isnan(unbroken[0]) and unbroken[2] == "no broken bonds at a spall plane"
    piston = pullback(t, rise - dip, rho_cl, 0.0, True)
    assert math.isnan(piston[0]) and "piston" in piston[2]
    # an auto run samples only its checks after the record (issue 22): a pullback that ends
    # there, or a plateau that comes there, is not measured from those samples
    record = rise - dip + ringing
    assert pullback(t, record, rho_cl, plateau, True, dense_until=9e-7)[0] == du
    late = pullback(t, record, rho_cl, plateau, True, dense_until=5.2e-7)
    assert math.isnan(late[0]) and "pullback ends after the free-surface record" in late[2]
    early = pullback(t, record, rho_cl, plateau, True, dense_until=3e-7)
    assert math.isnan(early[0]) and "plateau comes after the free-surface record" in early[2]
