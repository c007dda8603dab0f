"""One bond and whole lattices against the formulas of MODEL.md section 3."""

import math

import numpy as np
import pytest
from helpers import D, bond_kernel, constants, kernel_forces, particles, slots
from reference import bond_damping_reference, bond_forces_reference

from lsmstudy.kernels.bonds import WRAP_LIMIT, asin_series, bond_energy, rel_angle, wrap_angle
from lsmstudy.model.lattice import triangular_lattice


def perturbed(lat, rng, amp=0.02, rot=0.05):
    x = lat.x + amp * D * rng.standard_normal(lat.n_particles)
    y = lat.y + amp * D * rng.standard_normal(lat.n_particles)
    th = rot * rng.standard_normal(lat.n_particles)
    return x, y, th


def energy(lat, state, x, y, th, s, width=None, rotation=True):
    w = lat.width if width is None else width
    return bond_energy(slots(lat, state), particles(x, y, th), constants(s, w), rotation)


def reference(lat, state, x, y, th, s):
    return bond_forces_reference(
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


def test_lattice_geometry_and_periodic_bonds():
    lat = triangular_lattice(0, 6, 8, D, periodic=True)
    assert lat.n_particles == 48
    ok = lat.bond_exists
    # three forward bonds per particle, but only the in-row one on the last row
    assert np.count_nonzero(ok) == 8 * (3 * 5 + 1)
    i, j = lat.bond_i[ok], lat.bond_j[ok]
    rx = lat.x[j] - lat.x[i]
    ry = lat.y[j] + lat.bond_image[ok] * lat.width - lat.y[i]
    np.testing.assert_allclose(np.hypot(rx, ry), D, rtol=1e-12)
    np.testing.assert_allclose(np.arctan2(ry, rx), lat.bond_angle[ok], atol=1e-12)
    assert set(np.round(np.degrees(lat.bond_angle[ok]))) == {90.0, 30.0, -30.0}
    # every interior particle has six distinct neighbours
    pairs = {tuple(sorted(p)) for p in zip(i.tolist(), j.tolist(), strict=True)}
    assert len(pairs) == np.count_nonzero(ok)
    deg = np.bincount(np.r_[i, j], minlength=lat.n_particles)
    assert np.all(deg[(lat.row > 0) & (lat.row < 5)] == 6)


def test_kernel_matches_numpy_reference(alumina_springs):
    s = alumina_springs
    for row_start in (-3, 0):  # odd and even first rows
        lat = triangular_lattice(row_start, 21, 12, D, periodic=True)
        rng = np.random.default_rng(3)
        x, y, th = perturbed(lat, rng)
        state = lat.bond_exists.astype(np.uint8)
        state[rng.random(lat.n_slots) < 0.2] = 0  # some broken bonds
        fx, fy, tq = kernel_forces(lat, x, y, th, s, state=state)
        rfx, rfy, rtq, ren = reference(lat, state, x, y, th, s)
        scale = s.k_n * D * 0.02
        np.testing.assert_allclose(fx, rfx, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(fy, rfy, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(tq, rtq, rtol=0, atol=1e-12 * scale * D)
        assert energy(lat, state, x, y, th, s) == pytest.approx(ren, rel=1e-12)


@pytest.mark.parametrize("rotation", [True, False])
def test_damped_kernel_matches_numpy_reference(alumina_springs, rotation):
    """The dashpot inside the bond pass (its own compiled variant): springs plus F_i += gamma
    ((v_j - v_i) . n) n on every bond intact after the pass, gamma_f for the rows of a flyer
    of another material; none on a bond that breaks in it; each slot's g = gamma (dv . r) /
    |r|^2 in Books.slot_damping. Small and large turns (the series and the exact path), odd
    and even first rows."""
    s = alumina_springs
    gamma = 2 * 0.05 * math.sqrt(s.k_n * s.mass / 2)
    for row_start, amp, rot in ((-3, 0.02, 0.05), (0, 0.25, 2.0)):
        lat = triangular_lattice(row_start, 21, 12, D, periodic=True)
        rng = np.random.default_rng(7)
        x, y, th = perturbed(lat, rng, amp=amp, rot=rot)
        if not rotation:
            th = np.zeros_like(th)
        vel = rng.standard_normal((lat.n_particles, 2))
        state = lat.bond_exists.astype(np.uint8)
        state[rng.random(lat.n_slots) < 0.2] = 0
        flyer_end = 5 * lat.n_cols
        e_break = np.full(lat.n_slots, np.inf)
        e_break[rng.random(lat.n_slots) < 0.1] = 0.0  # these break in the pass
        damped = (vel, gamma, flyer_end, 3.0 * gamma)
        fx, fy, tq, after, _, sd = bond_kernel(lat, x, y, th, s, rotation, state, e_break, damped)
        assert np.any((after == 2) & (state == 1))  # some did break
        per_slot = np.where(lat.bond_i < flyer_end, 3.0 * gamma, gamma)
        dfx, dfy = bond_damping_reference(
            lat.bond_i, lat.bond_j, lat.bond_image, after, x, y, vel[:, 0], vel[:, 1], per_slot,
            lat.width,
        )  # fmt: skip
        sfx, sfy, stq, _ = reference(lat, after, x, y, th, s)
        dscale = np.abs(dfx).max()
        assert dscale > 0
        i, j = lat.bond_i, lat.bond_j
        rx = x[j] - x[i]
        ry = y[j] + lat.bond_image * lat.width - y[i]
        g = per_slot * ((vel[j, 0] - vel[i, 0]) * rx + (vel[j, 1] - vel[i, 1]) * ry)
        g = np.where(after == 1, g / (rx**2 + ry**2 + 1e-300), 0.0)
        np.testing.assert_allclose(sd, g, rtol=1e-13, atol=1e-13 * np.abs(g).max())
        scale = s.k_n * D * amp
        if rotation or amp < 0.1:  # without rotation the shear's 2 alpha is not wrapped
            np.testing.assert_allclose(fx, sfx + dfx, rtol=0, atol=1e-12 * scale)
            np.testing.assert_allclose(fy, sfy + dfy, rtol=0, atol=1e-12 * scale)
            np.testing.assert_allclose(tq, stq if rotation else 0.0, rtol=0, atol=1e-12 * scale * D)
        # the springs' part is the undamped kernel's to the bit (the dashpot adds to it)
        ufx, ufy, utq, _, _ = bond_kernel(lat, x, y, th, s, rotation, state, e_break)
        np.testing.assert_array_equal(tq, utq)
        np.testing.assert_allclose(fx - ufx, dfx, rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(fy - ufy, dfy, rtol=0, atol=1e-13 * scale)


def test_kernel_takes_the_exact_path_for_large_turns(alumina_springs):
    """Turns beyond the series' range (and beyond 90 deg) still match atan2."""
    s = alumina_springs
    lat = triangular_lattice(0, 8, 6, D, periodic=True)
    rng = np.random.default_rng(11)
    x, y, th = perturbed(lat, rng, amp=0.25, rot=2.0)
    state = lat.bond_exists.astype(np.uint8)
    fx, fy, tq = kernel_forces(lat, x, y, th, s)
    rfx, rfy, rtq, _ = reference(lat, state, x, y, th, s)
    scale = s.k_n * D * 0.25
    np.testing.assert_allclose(fx, rfx, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(tq, rtq, rtol=0, atol=1e-12 * scale * D)


def test_kernel_without_rotation_is_the_reference_at_zero_angles(alumina_springs):
    """The rotation-off kernel (its own compiled variant) ignores theta and books no torque."""
    s = alumina_springs
    lat = triangular_lattice(-1, 15, 12, D, periodic=True)
    rng = np.random.default_rng(5)
    x, y, th = perturbed(lat, rng)
    state = lat.bond_exists.astype(np.uint8)
    state[rng.random(lat.n_slots) < 0.2] = 0
    fx, fy, tq = kernel_forces(lat, x, y, th, s, rotation=False, state=state)
    rfx, rfy, _, ren = reference(lat, state, x, y, np.zeros_like(th), s)
    scale = s.k_n * D * 0.02
    np.testing.assert_allclose(fx, rfx, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(fy, rfy, rtol=0, atol=1e-12 * scale)
    assert np.all(tq == 0.0)
    assert energy(lat, state, x, y, th, s, rotation=False) == pytest.approx(ren, rel=1e-12)
    # the angles do matter with rotation on: the comparison can fail
    assert np.abs(kernel_forces(lat, x, y, th, s, state=state)[0] - rfx).max() > 1e-3 * scale


def test_forces_are_the_gradient_of_the_energy(alumina_springs):
    s = alumina_springs
    lat = triangular_lattice(0, 4, 4, D, periodic=False)
    rng = np.random.default_rng(5)
    x, y, th = perturbed(lat, rng, amp=0.03, rot=0.1)
    state = lat.bond_exists.astype(np.uint8)
    fx, fy, tq = kernel_forces(lat, x, y, th, s)
    h = 1e-6 * D
    for p in (0, 5, 9):
        for which, f, step in ((0, fx, h), (1, fy, h), (2, tq, 1e-6)):
            plus = [x.copy(), y.copy(), th.copy()]
            minus = [x.copy(), y.copy(), th.copy()]
            plus[which][p] += step
            minus[which][p] -= step
            grad = (energy(lat, state, *plus, s) - energy(lat, state, *minus, s)) / (2 * step)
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
    _, _, tq2 = kernel_forces(lat, x, y, np.zeros(lat.n_particles), s)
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
    assert np.abs(tq).max() > 1e-3 * scale * D  # torques are there to balance


def test_counter_rotation_beyond_pi_does_not_jump_the_shear(alumina_springs):
    """theta_i = -theta_j leaves delta_s unchanged, even past pi (wrap the sum, not each)."""
    s = alumina_springs
    lat = triangular_lattice(0, 1, 2, D, periodic=False)
    x, y = lat.x.copy(), lat.y.copy()
    y[1] += 0.001 * D  # a little stretch
    ref = kernel_forces(lat, x, y, np.zeros(2), s)
    for a in (0.3, 2.0, 3.5, 7.0):
        fx, fy, tq = kernel_forces(lat, x, y, np.array([a, -a]), s)
        np.testing.assert_allclose(fx, ref[0], atol=1e-12 * s.k_n * D)
        np.testing.assert_allclose(tq, ref[2], atol=1e-12 * s.k_n * D * D)


def test_a_shear_turn_is_the_same_past_pi_and_2_pi_less(alumina_springs):
    """theta_i + theta_j and theta_i + theta_j - 2 pi give the same shear. Past WRAP_LIMIT the
    row loop hands the slot to the exact path, which wraps; below it the loop takes the angle as
    it is: without that hand-over, 3.5 rad would be a shear of 3.5 rad, not of 3.5 - 2 pi."""
    s = alumina_springs
    lat = triangular_lattice(0, 1, 2, D, periodic=False)
    x, y = lat.x.copy(), lat.y.copy()
    y[1] += 0.001 * D
    for a in (2.9, 3.1, 3.5, 5.0, 9.0):
        fx, fy, tq = kernel_forces(lat, x, y, np.array([a / 2, a / 2]), s)
        b = a - 2 * math.pi  # the same turn: one of the two paths each side of WRAP_LIMIT
        rfx, rfy, rtq = kernel_forces(lat, x, y, np.array([b / 2, b / 2]), s)
        scale = s.k_n * D
        np.testing.assert_allclose(fx, rfx, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(fy, rfy, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(tq, rtq, rtol=0, atol=1e-12 * scale * D)
        assert np.abs(tq).max() > 1e-3 * scale * D  # a sheared bond: the torque is there
    assert 2.9 < WRAP_LIMIT < 3.1  # the loop above crosses it


def test_wrap_angle_is_in_range_and_the_same_angle():
    rng = np.random.default_rng(2)
    for a in np.concatenate([rng.uniform(-50, 50, 2000), [0.0, math.pi - 1e-9, -math.pi, 7.0]]):
        w = wrap_angle(a)
        assert -math.pi <= w < math.pi + 1e-15
        k = (a - w) / (2 * math.pi)
        assert abs(k - round(k)) < 1e-12
    assert wrap_angle(1.0) == 1.0 and wrap_angle(-3.0) == -3.0  # the identity inside the range


def test_series_and_exact_angle_match_libm():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        u = rng.uniform(-0.05, 0.05)
        assert asin_series(u) == pytest.approx(math.asin(u), rel=4.5e-16, abs=1e-19)  # 2 ulp
        ca = rng.uniform(0.5, 2.0)
        sa = rng.uniform(-0.06, 0.06) * ca
        assert rel_angle(sa, ca) == pytest.approx(math.atan2(sa, ca), rel=4.5e-16, abs=1e-19)
    assert rel_angle(1.0, -1.0) == pytest.approx(math.atan2(1.0, -1.0), rel=1e-15)


def test_static_homogeneous_strain_gives_back_effective_constants(alumina_springs):
    """Energy density of two homogeneous strains -> lambda, mu -> E', nu' (within 0.5 %)."""
    s = alumina_springs
    n_rows, n_cols = 16, 12
    lat = triangular_lattice(0, n_rows, n_cols, D, periodic=True)
    eps = 1e-6
    own = np.tile((lat.row >= 2) & (lat.row < n_rows - 3), 3)
    n_owner = np.count_nonzero((lat.row >= 2) & (lat.row < n_rows - 3))
    area = n_owner * math.sqrt(3) / 2 * D * D
    state = (own & lat.bond_exists).astype(np.uint8)

    def energy_density(exx, eyy):
        x, y = lat.x * (1 + exx), lat.y * (1 + eyy)
        u = energy(lat, state, x, y, np.zeros(lat.n_particles), s, lat.width * (1 + eyy))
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
    x, y = lat.x * (1 + exx), lat.y * (1 + eyy)
    lat.width *= 1 + eyy
    fx, fy, tq = kernel_forces(lat, x, y, np.zeros(lat.n_particles), s)
    inner = (lat.row >= 1) & (lat.row <= 12)
    scale = s.k_n * D * exx
    assert np.abs(fx[inner]).max() < 1e-9 * scale
    assert np.abs(fy[inner]).max() < 1e-9 * scale
    assert np.abs(tq[inner]).max() < 1e-9 * scale * D
    # the faces do carry the traction, so the check has teeth
    assert np.abs(fx[~inner]).max() > 0.1 * scale
