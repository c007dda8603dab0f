"""The paper's result in a small scene, the fracture energy budget, and the model's extremes."""

import math

import numpy as np
import pytest
from helpers import TIMING, D

import lsmstudy
from lsmstudy.case import resolve_case
from lsmstudy.diagnostics import bonds_per_row, contiguous_depths, damage_profile, slab_edges
from lsmstudy.scene import build_scene
from lsmstudy.simulation import ModelValidityError

LENGTH = 1e-3
SEEDS = (1, 2, 3)


def plate_impact(porosity, seed, velocity=600.0, **numerics):
    """Alumina, 1 mm x 0.3 mm at d = 10 um, a 0.5 mm flyer, 50 um voids."""
    return {
        "sample": {"length": LENGTH, "width": 0.3e-3, "particle_diameter": D},
        "drive": {"kind": "flyer", "thickness": 0.5e-3, "velocity": velocity},
        "voids": {"porosity": porosity, "diameter": 50e-6},
        "numerics": numerics,
        "outputs": {"n_probes": 0},
        "seed": seed,
    }


@pytest.fixture(scope="module")
def runs():
    # the dense sample has no random microstructure: one run stands for every seed
    dense = lsmstudy.simulate(plate_impact(0.0, SEEDS[0]))
    porous = [lsmstudy.simulate(plate_impact(0.2, s)) for s in SEEDS]
    return dense, porous


def collapsed_fraction(ds, lo, hi):
    depth = ds.void_depth.values
    sel = (depth >= lo) & (depth < hi)
    assert sel.sum() >= 3
    return float(np.mean(ds.void_area_ratio.values[sel] < 0.5))


def test_a_dense_sample_driven_above_eps_star_loses_two_thirds_of_its_bonds_throughout(runs):
    dense, _ = runs
    profile = dense.damage_profile.values
    # every slab but the last two (the free surface releases the stress there)
    np.testing.assert_allclose(profile[:-2], 2 / 3, atol=0.04)
    assert float(dense.shielded_depth) < 0.1 * LENGTH
    assert float(dense.damaged_depth) > 0.85 * LENGTH


def test_porous_samples_shield_their_far_half(runs):
    dense, porous = runs
    near = np.mean([collapsed_fraction(ds, 0, LENGTH / 4) for ds in porous])
    far = np.mean([collapsed_fraction(ds, LENGTH / 2, LENGTH) for ds in porous])
    shielded = np.mean([float(ds.shielded_depth) for ds in porous])
    assert near > 0.9  # the voids near the impact face collapse...
    assert far < 0.5  # ...the far half keeps most of its voids...
    assert shielded > 0.2 * LENGTH  # ...and is not severely damaged,
    assert shielded > 3 * float(dense.shielded_depth)  # where the dense sample is
    for ds in porous:  # the profile falls from the face to the rear
        prof = ds.damage_profile.values
        assert np.nanmean(prof[:5]) > 0.9 > 0.5 > np.nanmean(prof[-5:])
        cp = ds.void_collapse_profile.values
        assert np.nanmean(cp[:5]) > np.nanmean(cp[-5:])


def test_the_energy_budget_closes_in_a_fracturing_porous_run(runs):
    dense, porous = runs
    for ds in (dense, *porous):
        assert float(ds.fracture_energy[-1]) > 0 and float(ds.friction_energy[-1]) > 0
        # kinetic + strain + fracture + friction = initial (MODEL.md section 9: below 1e-2)
        total = ds.kinetic_energy + ds.strain_energy + ds.fracture_energy + ds.friction_energy
        e0 = float(total[0])
        assert float(np.max(np.abs(total - e0))) / e0 < 1e-2
        assert float(ds.max_energy_error) < 1e-2
        assert np.all(np.diff(ds.friction_energy.values) >= 0)
        assert np.all(np.diff(ds.fracture_energy.values) >= 0)
        assert np.all(np.diff(ds.damage_fraction.values) >= 0)  # irreversible


def test_the_damage_map_agrees_with_the_profile(runs):
    _, porous = runs
    ds = porous[0]
    depth, dmg = ds.particle_depth.values, ds.particle_damage.values
    assert depth.size == int(ds.n_particles) - round(0.5e-3 / (math.sqrt(3) / 2 * D)) * 30
    assert np.nanmean(dmg[depth < LENGTH / 4]) > np.nanmean(dmg[depth > 3 * LENGTH / 4])
    assert float(ds.measured_porosity) == pytest.approx(0.2, abs=0.01)
    assert int(ds.n_voids) == ds.void_area_ratio.size


def test_a_porous_fracturing_run_is_bit_for_bit_reproducible_on_any_thread_count():
    case = plate_impact(0.2, 5)
    case["numerics"] = {"end_time": 4e-8}
    a = lsmstudy.simulate(case, threads=1)
    b = lsmstudy.simulate(case, threads=2)
    assert float(a.damage_fraction[-1]) > 0.01
    for name in a.data_vars:
        if name not in TIMING:
            np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_damaged_and_shielded_depth_follow_their_definitions():
    edges = slab_edges(20, 6, 1.0, 19.0)  # rows 0..19, slabs of 6 rows, the last of 2
    np.testing.assert_allclose(edges, [0, 5.5, 11.5, 17.5, 19])
    assert contiguous_depths(np.array([0.9, 0.6, 0.2, 0.1]), edges, 0.5) == (11.5, 7.5)
    assert contiguous_depths(np.array([0.9, 0.6, 0.7, 0.8]), edges, 0.5) == (19.0, 0.0)
    assert contiguous_depths(np.array([0.1, 0.6, 0.2, 0.1]), edges, 0.5) == (0.0, 7.5)
    # bonds count in the slab of their near end's row; a uniform lattice does not alias
    mask = np.zeros((3, 20, 4), bool)
    mask[1:, :, :] = True  # the +-30 deg slots of every row
    per_row = bonds_per_row(mask.ravel(), 20, 4)
    np.testing.assert_array_equal(per_row, 8)
    prof = damage_profile(np.full(20, 12.0), per_row.astype(float), 6)
    np.testing.assert_allclose(prof, 2 / 3)
    mask[:, 7, 0] = False  # rows count their own slots only
    per_row = bonds_per_row(mask.ravel(), 20, 4)
    assert per_row[7] == 6 and per_row.sum() == 158


EXTREMES = [
    (50.0, 0.3, 2),
    (50.0, 0.0, 20),
    (3000.0, 0.0, 5),
    (3000.0, 0.3, 2),
    (3000.0, 0.3, 20),
    (1000.0, 0.1, 10),
]


@pytest.mark.slow
@pytest.mark.parametrize("limit", [False, True])
@pytest.mark.parametrize("velocity,porosity,void_d", EXTREMES)
def test_extremes_run_consistently_or_stop_with_the_validity_message(
    velocity, porosity, void_d, limit
):
    case = {
        "sample": {"length": 0.6e-3, "width": 0.25e-3, "particle_diameter": D},
        "drive": {"kind": "flyer", "thickness": 0.2e-3, "velocity": velocity},
        "voids": {"porosity": porosity, "diameter": void_d * D},
        "outputs": {"n_probes": 1},
        "seed": 3,
    }
    if limit:
        c_max = build_scene(resolve_case(case)).max_time_step_factor
        case["numerics"] = {"time_step_factor": c_max}
    try:
        ds = lsmstudy.simulate(case)
    except ModelValidityError as err:
        assert err.status in {"non_finite", "energy_error", "interpenetration"}
        assert "lower" in str(err).lower()  # it says what to change
        return
    for name in ds.data_vars:
        values = ds[name].values
        if name.startswith("void_") or name in {"pullback_velocity", "spall_strength"}:
            continue  # NaN by definition where there is no void or no pullback
        if name in {"particle_damage", "damage_profile", "collapsed_void_fraction"}:
            continue
        assert np.all(np.isfinite(values)), name
    assert float(ds.max_energy_error) <= 0.05
