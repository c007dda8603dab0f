"""The set-up made linear in the scene (issue 22, item 4) gives what the quadratic one gave:
the voids, their rims and rim bonds, and the stability limits, against the references in
setup_reference.py (the algorithms as they were)."""

import numpy as np
import pytest
from helpers import ALUMINA_SPRINGS, D
from setup_reference import (
    circle_sites_reference,
    damped_limit_reference,
    grain_ids_reference,
    place_voids_reference,
    slab_flags_reference,
    void_rim_bonds_reference,
)

from lsmstudy.model import stability
from lsmstudy.model.case import resolve_case
from lsmstudy.model.microstructure import (
    circle_sites,
    grain_ids,
    place_voids,
    removed_sites,
    streams,
)
from lsmstudy.model.scene import build_scene
from lsmstudy.run.diagnostics import VoidRims, rim_bonds, slab_flags, slab_of_rows
from lsmstudy.run.simulation import Simulation


def test_circle_sites_as_before_on_random_circles():
    rng = np.random.default_rng(3)
    n_rows, n_cols = 60, 25
    for _ in range(400):
        dv = rng.uniform(0.5, 12.0) * D
        xc = rng.uniform(-2 * D, 55 * D)
        yc = rng.uniform(0, n_cols * D)
        new = circle_sites(xc, yc, dv, n_rows, n_cols, D)
        old = circle_sites_reference(xc, yc, dv, n_rows, n_cols, D)
        for a, b in zip(new, old, strict=True):
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    "seed,porosity,diameter,spread",
    [(1, 0.15, 6 * D, 0.0), (2, 0.3, 4 * D, 0.0), (3, 0.2, 5 * D, 0.4), (4, 0.1, 2.5 * D, 0.0)],
)
def test_place_voids_as_before(seed, porosity, diameter, spread):
    n_rows, n_cols = 80, 40
    new = place_voids(porosity, diameter, spread, n_rows, n_cols, D, streams(seed)[0])
    old = place_voids_reference(porosity, diameter, spread, n_rows, n_cols, D, streams(seed)[0])
    assert new.n_voids == old.n_voids > 3
    for name in ("centre_x", "centre_y", "diameter", "removed", "owner", "rim", "rim_start"):
        a, b = getattr(new, name), getattr(old, name)
        assert a.dtype == b.dtype, name
        np.testing.assert_array_equal(a, b, err_msg=name)
    assert new.porosity == old.porosity
    # what scene.describe counts: the same placement, without the rims
    removed = removed_sites(porosity, diameter, spread, n_rows, n_cols, D, streams(seed)[0])
    assert removed == np.count_nonzero(old.removed)


@pytest.mark.parametrize("seed", range(5))
def test_dense_placements_as_before(seed):
    # most candidates of a dense placement are refused at their first blocked site (the
    # placement stops looking there): the same voids, and the same refusal where the
    # porosity cannot be reached
    from lsmstudy.model.case import CaseError

    args = (0.35 if seed < 4 else 0.48, 3 * D, 0.3 * (seed % 2), 30, 12, D)
    try:
        old = place_voids_reference(*args, streams(seed)[0])
    except CaseError as exc:
        with pytest.raises(CaseError) as new:
            place_voids(*args, streams(seed)[0])
        assert str(new.value) == str(exc)
        assert seed >= 4
        return
    assert seed < 4
    new = place_voids(*args, streams(seed)[0])
    for name in ("centre_x", "centre_y", "diameter", "removed", "owner", "rim", "rim_start"):
        np.testing.assert_array_equal(getattr(new, name), getattr(old, name), err_msg=name)
    assert removed_sites(*args, streams(seed)[0]) == np.count_nonzero(old.removed)


@pytest.mark.parametrize(
    "size,n_rows,n_cols",
    [(20e-6, 120, 60), (45e-6, 50, 9), (200e-6, 30, 20), (7e-6, 40, 31), (1e-3, 4, 3)],
)
def test_grain_ids_as_before(size, n_rows, n_cols):
    for seed in range(3):
        new = grain_ids(size, n_rows, n_cols, D, streams(seed)[1])
        old = grain_ids_reference(size, n_rows, n_cols, D, streams(seed)[1])
        assert new.dtype == old.dtype
        np.testing.assert_array_equal(new, old)


def test_grain_ids_tie_goes_to_the_lowest_seed():
    from lsmstudy.model.microstructure import nearest_seed

    # seed 0 at (1, 0), seeds 1 to 3 on the origin: the points on x = 0.5 are as near to all
    # four (the lowest wins: 0), the third point nearest to the origin's three (1)
    x = np.array([0.5, 0.5, 0.2])
    y = np.array([0.0, 0.3, 0.1])
    sx = np.array([1.0, 0.0, 0.0, 0.0])
    sy = np.zeros(4)
    np.testing.assert_array_equal(nearest_seed(x, y, sx, sy, 1.0, 1.0, 0.25), [0, 0, 1])


def porous_sim(porosity=0.3, diameter=25e-6, seed=5):
    case = {
        "sample": {"length": 0.3e-3, "width": 0.08e-3, "particle_diameter": D},
        "drive": {"kind": "flyer", "thickness": 0.05e-3, "velocity": 100.0},
        "voids": {"porosity": porosity, "diameter": diameter},
        "seed": seed,
    }
    return Simulation(build_scene(resolve_case(case)))


@pytest.mark.parametrize("seed", [5, 6])
def test_void_rim_bonds_as_before_with_shared_rims_and_periodic_images(seed):
    sim = porous_sim(seed=seed)
    lat = sim.scene.lattice
    rims = VoidRims(sim)
    bonds, start = void_rim_bonds_reference(sim)
    assert rims.bonds.dtype == bonds.dtype and rims.bond_start.dtype == start.dtype
    np.testing.assert_array_equal(rims.bonds, bonds)
    np.testing.assert_array_equal(rims.bond_start, start)
    # the case holds what makes it hard: a particle on two rims, a bond in two voids' lists,
    # and rim bonds across the periodic boundary
    void_of = np.repeat(np.arange(rims.rim_start.size - 1), np.diff(rims.rim_start))
    assert np.bincount(rims.rim).max() >= 2
    assert np.unique(rims.bonds).size < rims.bonds.size
    assert np.any(lat.bond_image[rims.bonds] != 0)
    assert void_of.size == rims.rim.size


def test_rim_bonds_as_the_scan_on_random_rims():
    rng = np.random.default_rng(0)
    n = 500
    bond_j = rng.integers(0, n, 3 * n).astype(np.int32)
    target = rng.random(3 * n) < 0.8
    sizes = rng.integers(0, 12, 40)
    rim = np.concatenate([rng.choice(n, s, replace=False) for s in sizes]).astype(np.int64)
    start = np.r_[0, np.cumsum(sizes)].astype(np.int64)
    bonds, bstart = rim_bonds(rim, start, bond_j, target, n)
    i = np.tile(np.arange(n), 3)
    for v in range(sizes.size):
        on = np.zeros(n, bool)
        on[rim[start[v] : start[v + 1]]] = True
        want = np.flatnonzero(target & (on[i] | on[bond_j]))
        np.testing.assert_array_equal(bonds[bstart[v] : bstart[v + 1]], want)
    assert bstart[-1] == bonds.size


@pytest.mark.parametrize("rotation", [True, False])
@pytest.mark.parametrize("zeta", [0.02, 0.05, 0.1, 0.2, 0.5, 1.0])
def test_damped_lattice_limit_as_before(rotation, zeta):
    spr = ALUMINA_SPRINGS
    undamped = stability.max_time_step_factor(spr, rotation, 0.0)
    kt, ct = stability._dynamical_matrices(spr, rotation, 48)
    gamma = stability._gamma(spr, zeta)
    to_dt = spr.d / spr.c_l
    new = stability._damped_limit(kt, ct, gamma, to_dt, undamped)
    assert new == damped_limit_reference(kt, ct, gamma, to_dt, undamped)


@pytest.mark.parametrize("rotation", [True, False])
@pytest.mark.parametrize("zeta", [0.0, 0.05])
def test_lattice_limit_as_its_parts_gave_it(rotation, zeta):
    # max_time_step_factor makes the matrices and omega^2 once for the undamped limit and the
    # bisection: what lattice_frequencies and _damped_limit make them from, to the bit
    spr = ALUMINA_SPRINGS
    undamped = 2.0 / (float(stability.lattice_frequencies(spr, rotation).max()) * spr.d / spr.c_l)
    want = undamped
    if zeta:
        kt, ct = stability._dynamical_matrices(spr, rotation, 48)
        gamma = stability._gamma(spr, zeta)
        want = stability._damped_limit(kt, ct, gamma, spr.d / spr.c_l, undamped)
    assert stability.max_time_step_factor.__wrapped__(spr, rotation, zeta) == want


@pytest.mark.parametrize("flyer", ["copper", "tungsten", "steel"])
@pytest.mark.parametrize("zeta", [0.05, 0.3])
def test_damped_strip_limit_as_before(flyer, zeta):
    from lsmstudy.model.flyer import interface_stiffness
    from lsmstudy.model.materials import PRESETS, matched_springs

    spr = ALUMINA_SPRINGS
    fspr, _ = matched_springs(PRESETS[flyer], D, "strain")
    k_if = interface_stiffness(fspr.k_n, spr.k_n)
    kt, ct = stability._strip_matrices(spr, fspr, k_if, True, 6, 32)
    to_dt = spr.d / spr.c_l
    c_s = 2.0 / (np.sqrt(float(np.linalg.eigvalsh(kt).max())) * to_dt)
    new = stability._damped_limit(kt, ct * zeta, 1.0, to_dt, c_s)
    assert new == damped_limit_reference(kt, ct * zeta, 1.0, to_dt, c_s)


def test_radius_of_a_subset_is_that_of_the_whole_batch():
    # what the subset bisection relies on: each matrix's eigenvalues do not depend on the batch
    kt, ct = stability._dynamical_matrices(ALUMINA_SPRINGS, True, 48)
    dt = 0.9 * ALUMINA_SPRINGS.d / ALUMINA_SPRINGS.c_l
    gamma = stability._gamma(ALUMINA_SPRINGS, 0.1)
    per_k = stability._radii(kt, ct, dt, gamma)
    pick = np.array([5, 77, 1000, 2303])
    np.testing.assert_array_equal(stability._radii(kt[pick], ct[pick], dt, gamma), per_k[pick])


def flyer_limit_reference(target, flyer, k_if, rotation, zeta):
    """flyer_time_step_factor as before: the strip's damped limit always bisected in full."""
    c_t = stability.max_time_step_factor(target, rotation, zeta)
    c_f = stability.max_time_step_factor(flyer, rotation, zeta) * target.c_l / flyer.c_l
    kt, ct = stability._strip_matrices(target, flyer, k_if, rotation, 6, 32)
    to_dt = target.d / target.c_l
    c_s = 2.0 / (np.sqrt(float(np.linalg.eigvalsh(kt).max())) * to_dt)
    c_s = damped_limit_reference(kt, ct * zeta, 1.0, to_dt, c_s)
    limits = {"target": c_t, "flyer": c_f, "interface": c_s}
    which = min(limits, key=lambda k: (limits[k], k != "target"))
    return limits[which], which


@pytest.mark.slow
@pytest.mark.parametrize("flyer,zeta", [("copper", 0.5), ("boron_carbide", 0.05), ("heavy", 0.05)])
def test_flyer_limit_as_before(flyer, zeta):
    # (the reference bisects the strip in full: some 20 s a case)
    import dataclasses

    from lsmstudy.model.flyer import interface_stiffness
    from lsmstudy.model.materials import PRESETS, matched_springs

    spr = ALUMINA_SPRINGS
    if flyer == "heavy":  # the interface sets the limit (test_flyer)
        mat = dataclasses.replace(PRESETS["alumina"], youngs_modulus=370e11, density=3900e2)
        fspr = matched_springs(mat, D)[0]
        k_if = fspr.k_n + spr.k_n
    else:
        fspr = matched_springs(PRESETS[flyer], D)[0]
        k_if = interface_stiffness(fspr.k_n, spr.k_n)
    got = stability.flyer_time_step_factor.__wrapped__(spr, fspr, k_if, True, zeta)
    assert got == flyer_limit_reference(spr, fspr, k_if, True, zeta)
    assert (got[1] == "interface") == (flyer == "heavy")


def test_slab_flags_as_the_loop_over_slabs():
    rng = np.random.default_rng(2)
    for n_rows in (1, 5, 37, 200):
        slab = slab_of_rows(n_rows, 6)
        n_slabs = int(slab.max()) + 1
        for _ in range(50):
            counted = rng.random(n_rows) < rng.uniform(0.3, 1.0)
            whole = rng.random(n_rows) < rng.uniform(0.5, 1.0)
            dominant = np.where(whole, rng.integers(0, rng.integers(1, 4), n_rows), -1)
            in_rear = whole & (rng.random(n_rows) < 0.9)
            got = slab_flags(slab, n_slabs, counted, whole, dominant, in_rear)
            want = slab_flags_reference(slab, n_slabs, counted, whole, dominant, in_rear)
            for a, b in zip(got, want, strict=True):
                np.testing.assert_array_equal(a, b)
