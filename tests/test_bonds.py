"""One bond and whole lattices against the formulas of MODEL.md section 3."""

import math

import numpy as np
import pytest
from conftest import D, kernel_forces

from lsmstudy.kernels.bonds import bond_energy, bond_forces_reference, rel_angle
from lsmstudy.lattice import triangular_lattice


def perturbed(lat, rng, amp=0.02, rot=0.05):
    x = lat.x + amp * D * rng.standard_normal(lat.n_particles)
    y = lat.y + amp * D * rng.standard_normal(lat.n_particles)
    th = rot * rng.standard_normal(lat.n_particles)
    return x, y, th


def test_lattice_geometry_and_periodic_bonds():
    lat = triangular_lattice(0, 6, 8, D, periodic=True)
    assert lat.n_particles == 48
    # interior rows have 6 bonds per particle; 3 forward bonds per particle but the last row
    assert lat.n_bonds == 8 * (3 * 5 + 1)
    rx = lat.x[lat.bond_j] - lat.x[lat.bond_i]
    ry = lat.y[lat.bond_j] + lat.bond_image * lat.width - lat.y[lat.bond_i]
    np.testing.assert_allclose(np.hypot(rx, ry), D, rtol=1e-12)
    np.testing.assert_allclose(np.arctan2(ry, rx), lat.bond_angle, atol=1e-12)
    assert set(np.round(np.degrees(lat.bond_angle))) == {90.0, 30.0, -30.0}
    assert np.all(np.diff(lat.bond_i) >= 0)  # sorted for the chunked kernel


def test_kernel_matches_numpy_reference(alumina_springs):
    s = alumina_springs
    lat = triangular_lattice(-3, 20, 12, D, periodic=True)
    rng = np.random.default_rng(3)
    x, y, th = perturbed(lat, rng)
    fx, fy, tq = kernel_forces(lat, x, y, th, s)
    state = np.ones(lat.n_bonds, np.uint8)
    rfx, rfy, rtq, ren = bond_forces_reference(
        lat.bond_i,
        lat.bond_j,
        lat.bond_image,
        lat.bond_angle,
        state,
        x,
        y,
        th,
        s.k_n,
        s.k_s,
        D,
        lat.width,
    )
    scale = s.k_n * D * 0.02
    np.testing.assert_allclose(fx, rfx, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(fy, rfy, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(tq, rtq, rtol=0, atol=1e-12 * scale * D)
    en = bond_energy(
        lat.bond_i,
        lat.bond_j,
        lat.bond_image,
        np.cos(lat.bond_angle),
        np.sin(lat.bond_angle),
        state,
        x,
        y,
        th,
        s.k_n,
        s.k_s,
        D,
        lat.width,
        True,
    )
    assert en == pytest.approx(ren, rel=1e-12)


def test_forces_are_the_gradient_of_the_energy(alumina_springs):
    s = alumina_springs
    lat = triangular_lattice(0, 4, 4, D, periodic=False)
    rng = np.random.default_rng(5)
    x, y, th = perturbed(lat, rng, amp=0.03, rot=0.1)
    state = np.ones(lat.n_bonds, np.uint8)
    c0, s0 = np.cos(lat.bond_angle), np.sin(lat.bond_angle)

    def energy(x, y, th):
        return bond_energy(
            lat.bond_i,
            lat.bond_j,
            lat.bond_image,
            c0,
            s0,
            state,
            x,
            y,
            th,
            s.k_n,
            s.k_s,
            D,
            0.0,
            True,
        )

    fx, fy, tq = kernel_forces(lat, x, y, th, s)
    h = 1e-6 * D
    for p in (0, 5, 9):
        for arr, f, step in ((x, fx, h), (y, fy, h), (th, tq, 1e-6)):
            a, b = arr.copy(), arr.copy()
            a[p] += step
            b[p] -= step
            args_a = [a if arr is q else q for q in (x, y, th)]
            args_b = [b if arr is q else q for q in (x, y, th)]
            grad = (energy(*args_a) - energy(*args_b)) / (2 * step)
            assert -grad == pytest.approx(f[p], rel=1e-5, abs=1e-9 * abs(fx).max() * D)


def test_rigid_rotation_gives_no_force_or_torque(alumina_springs):
    s = alumina_springs
    lat = triangular_lattice(0, 12, 12, D, periodic=False)
    a = math.radians(30.0)
    x = math.cos(a) * lat.x - math.sin(a) * lat.y + 3 * D
    y = math.sin(a) * lat.x + math.cos(a) * lat.y - 2 * D
    th = np.full(lat.n_particles, a)
    fx, fy, tq = kernel_forces(lat, x, y, th, s)
    bound = 1e-12 * s.k_n * D
    assert np.abs(fx).max() < bound and np.abs(fy).max() < bound
    assert np.abs(tq).max() < bound * D
    # without the theta update the same rotation is a shear of every bond: the check can fail
    fx2, _, tq2 = kernel_forces(lat, x, y, np.zeros(lat.n_particles), s)
    assert np.abs(tq2).max() > 1e-3 * s.k_n * D * D


def test_force_and_torque_balance_conserve_momentum(alumina_springs):
    s = alumina_springs
    lat = triangular_lattice(0, 15, 10, D, periodic=False)
    x, y, th = perturbed(lat, np.random.default_rng(7), amp=0.05, rot=0.3)
    fx, fy, tq = kernel_forces(lat, x, y, th, s)
    scale = np.abs(fx).max()
    assert abs(fx.sum()) < 1e-12 * scale * lat.n_particles
    assert abs(fy.sum()) < 1e-12 * scale * lat.n_particles
    ang = np.sum(x * fy - y * fx + tq)
    assert abs(ang) < 1e-12 * scale * D * 10 * lat.n_particles


def test_counter_rotation_beyond_pi_does_not_jump_the_shear(alumina_springs):
    """theta_i = -theta_j leaves delta_s unchanged, even past pi (wrap the sum, not each)."""
    s = alumina_springs
    lat = triangular_lattice(0, 1, 2, D, periodic=False)
    x, y = lat.x.copy(), lat.y.copy()
    y[1] += 0.001 * D  # a little stretch
    for a in (0.3, 2.0, 3.5, 7.0):
        th = np.array([a, -a])
        fx, fy, tq = kernel_forces(lat, x, y, th, s)
        ref = kernel_forces(lat, x, y, np.zeros(2), s)
        np.testing.assert_allclose(fx, ref[0], atol=1e-12 * s.k_n * D)
        np.testing.assert_allclose(tq, ref[2], atol=1e-12 * s.k_n * D * D)


def test_small_angle_series_matches_atan2():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        ca = rng.uniform(0.5, 2.0)
        sa = rng.uniform(-0.12, 0.12) * ca
        assert rel_angle(sa, ca) == pytest.approx(
            math.atan2(sa, ca), rel=4.5e-16, abs=1e-19
        )  # 2 ulp
    assert rel_angle(1.0, -1.0) == pytest.approx(math.atan2(1.0, -1.0), rel=1e-15)


def homogeneous(lat, exx, eyy):
    return lat.x * (1 + exx), lat.y * (1 + eyy)


def test_static_homogeneous_strain_gives_back_effective_constants(alumina_springs):
    """Energy density of two homogeneous strains -> lambda, mu -> E', nu' (within 0.5 %)."""
    s = alumina_springs
    n_rows, n_cols = 16, 12
    lat = triangular_lattice(0, n_rows, n_cols, D, periodic=True)
    eps = 1e-6
    own = (lat.row[lat.bond_i] >= 2) & (lat.row[lat.bond_i] < n_rows - 3)
    n_owner = np.count_nonzero((lat.row >= 2) & (lat.row < n_rows - 3))
    area = n_owner * math.sqrt(3) / 2 * D * D
    c0, s0 = np.cos(lat.bond_angle), np.sin(lat.bond_angle)
    state = own.astype(np.uint8)

    def energy_density(exx, eyy):
        x, y = homogeneous(lat, exx, eyy)
        u = bond_energy(
            lat.bond_i,
            lat.bond_j,
            lat.bond_image,
            c0,
            s0,
            state,
            x,
            y,
            np.zeros(lat.n_particles),
            s.k_n,
            s.k_s,
            D,
            lat.width * (1 + eyy),
            True,
        )
        return u / area

    w1 = energy_density(eps, 0.0)  # 1/2 (lambda + 2 mu) eps^2
    w2 = energy_density(eps, eps)  # 2 (lambda + mu) eps^2
    m = 2 * w1 / eps**2
    lam_mu = w2 / (2 * eps**2)
    mu = m - lam_mu
    lam = lam_mu - mu
    e_eff = 4 * mu * (lam + mu) / (lam + 2 * mu)
    nu_eff = lam / (lam + 2 * mu)
    assert e_eff == pytest.approx(s.e_eff, rel=5e-3)
    assert nu_eff == pytest.approx(s.nu_eff, rel=5e-3)


def test_homogeneous_strain_leaves_no_net_force_or_torque_inside(alumina_springs):
    s = alumina_springs
    lat = triangular_lattice(0, 14, 10, D, periodic=True)
    exx, eyy = 2e-3, -1e-3
    x, y = homogeneous(lat, exx, eyy)
    lat_w = triangular_lattice(0, 14, 10, D, periodic=True)
    lat_w.width = lat.width * (1 + eyy)
    fx, fy, tq = kernel_forces(lat_w, x, y, np.zeros(lat.n_particles), s)
    inner = (lat.row >= 1) & (lat.row <= 12)
    scale = s.k_n * D * exx
    assert np.abs(fx[inner]).max() < 1e-9 * scale
    assert np.abs(tq[inner]).max() < 1e-9 * scale * D
    # the faces do carry the traction, so the check has teeth
    assert np.abs(fx[~inner]).max() > 0.1 * scale
