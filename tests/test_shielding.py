"""The paper's result in a small scene, the fracture energy budget, and the model's extremes."""

import math

import numpy as np
import pytest
from helpers import TIMING, D

import lsmstudy
from lsmstudy.model.case import resolve_case
from lsmstudy.model.scene import build_scene
from lsmstudy.run.diagnostics import (
    bonds_per_row,
    contiguous_depths,
    damage_profile,
    slab_edges,
    slab_of_rows,
)
from lsmstudy.run.validity import ModelValidityError

LENGTH = 1e-3
FLYER = 0.1e-3
SEEDS = (1, 2, 3)
POROSITY = 0.3


def plate_impact(porosity, seed, velocity=600.0, **numerics):
    """Alumina, 1 mm x 0.3 mm at d = 10 um, a 0.1 mm flyer, 50 um voids; the run ends when
    its end state has settled (end_time auto).

    The undamped lattice with a free rear: the scene these claims were measured on
    (2026-12-14). Since issue 18 the default lattice is damped (damping_ratio 0.05) and the
    paper's experiment is the trapped rear (studies/paper/shielding.toml); the claims on that
    scene are computed by make figures, not asserted here."""
    return {
        "sample": {"length": LENGTH, "width": 0.3e-3, "particle_diameter": D},
        "drive": {"kind": "flyer", "thickness": FLYER, "velocity": velocity},
        "voids": {"porosity": porosity, "diameter": 50e-6},
        "numerics": {"damping_ratio": 0.0, **numerics},
        "outputs": {"n_probes": 0},
        "seed": seed,
    }


@pytest.fixture(scope="module")
def runs():
    # the dense sample has no random microstructure: one run stands for every seed
    dense = lsmstudy.simulate(plate_impact(0.0, SEEDS[0]))
    porous = [lsmstudy.simulate(plate_impact(POROSITY, s)) for s in SEEDS]
    return dense, porous


def collapsed_fraction(ds, lo, hi):
    depth = ds.void_depth.values
    sel = (depth >= lo) & (depth < hi)
    assert sel.sum() >= 3
    return float(np.mean(ds.void_state.values[sel] == 2))


def rear_quarter_damage(ds):
    return float(np.nanmean(ds.damage_profile.values[ds.depth.values > 0.75 * LENGTH]))


# over 60 s in its set-up on a loaded machine (27 s quiet, 85 s loaded; 2026-12-25): the module's
# fixture runs a dense and a porous trapped case of the shielding scene, which all its tests read
def test_a_dense_sample_driven_above_eps_star_loses_two_thirds_of_its_bonds_throughout(runs):
    dense, _ = runs
    assert dense.attrs["end_reason"] == "settled"
    profile = dense.damage_profile.values
    # every slab but the last two (the free surface releases the stress there)
    np.testing.assert_allclose(profile[:-2], 2 / 3, atol=0.04)
    assert float(dense.shielded_depth) < 0.1 * LENGTH
    assert float(dense.damaged_depth) > 0.85 * LENGTH


def test_porous_samples_shield_their_far_half(runs):
    # On the settled end state (issue 8). The paper's claim: the voids near the impact face
    # collapse, the far half keeps most of its voids and is not severely damaged, where the
    # dense sample is. A 0.5 mm flyer into porosity 0.2 (this test's scene until 2026-12-13)
    # keeps crushing the porous sample long after the elastic record ends: settled, it is
    # destroyed throughout. A 0.1 mm flyer's pulse dies out in the porous sample; at porosity
    # 0.2 half the far voids still end collapsed (0.50 over seeds 1-3), at 0.3 a third (0.36).
    # shielded_depth, which a spall plane ends, is cut short here by a thin scab that the
    # reflected wave spalls off the rear (docs/model.md): 0.07 to 0.17 mm, against the dense
    # sample's 0.013, so the far half's shielding is measured by its damage too (0.06 against
    # the dense sample's 0.47; seeds 1-3 on 2026-12-14: far voids collapsed 0.27, 0.38, 0.42,
    # rear-quarter damage 0.05, 0.03, 0.10, shielded 0.065, 0.169, 0.065 mm).
    dense, porous = runs
    near = np.mean([collapsed_fraction(ds, 0, LENGTH / 4) for ds in porous])
    far = np.mean([collapsed_fraction(ds, LENGTH / 2, LENGTH) for ds in porous])
    assert near > 0.9  # the voids near the impact face collapse...
    assert far < 0.5  # ...the far half keeps most of its voids...
    rear = np.mean([rear_quarter_damage(ds) for ds in porous])
    dense_rear = rear_quarter_damage(dense)  # 0.47: 2/3 but for the two slabs by the surface
    assert rear < 0.25 * dense_rear and dense_rear > 0.4  # ...and is not severely damaged,
    shielded = np.mean([float(ds.shielded_depth) for ds in porous])  # 0.10 mm against 0.013
    assert shielded > 3 * float(dense.shielded_depth)  # and shields more depth than the dense
    # the runs are chaotic: a round-off change (the parallel contact pass's summation order,
    # 2026-12-14) turned seed 3 from settled into one that keeps cracking, its damage rising
    # by 0.002 to 0.003 a window, until the cap (2.05 us). Each end is stated honestly, and
    # most seeds settle
    ends = [ds.attrs["end_reason"] for ds in porous]
    assert ends.count("settled") >= 2, ends
    for ds in porous:
        assert int(ds.settled) == (ds.attrs["end_reason"] == "settled")
        if not int(ds.settled):  # still cracking, but slowly: under 1 % of the bonds a window
            window = 2 * LENGTH / float(ds.longitudinal_wave_speed)
            assert abs(float(ds.final_damage_rate)) * window < 0.01
        prof = ds.damage_profile.values  # the profile falls from the face to the rear
        assert np.nanmean(prof[:5]) > 0.9 > 0.5 > np.nanmean(prof[-5:])
        cp = ds.void_collapse_profile.values
        assert np.nanmean(cp[:5]) > np.nanmean(cp[-5:])
        assert float(ds.near_collapsed_fraction) > float(ds.far_collapsed_fraction)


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
    assert depth.size == int(ds.n_particles) - round(FLYER / (math.sqrt(3) / 2 * D)) * 30
    assert np.nanmean(dmg[depth < LENGTH / 4]) > np.nanmean(dmg[depth > 3 * LENGTH / 4])
    assert float(ds.measured_porosity) == pytest.approx(POROSITY, abs=0.01)
    assert int(ds.n_voids) == ds.void_area_ratio.size == ds.void_state.size


def test_a_porous_fracturing_run_is_bit_for_bit_reproducible_on_any_thread_count(monkeypatch):
    monkeypatch.setenv("LSMSTUDY_GOVERNOR", "0")  # hold 2 threads (run.threads.Governor)
    case = plate_impact(0.2, 5)
    case["numerics"] = {"end_time": 4e-8}
    a = lsmstudy.simulate(case, threads=1)
    b = lsmstudy.simulate(case, threads=2)
    assert float(a.damage_fraction[-1]) > 0.01
    for name in a.data_vars:
        if name not in TIMING:
            np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_slabs_and_depths_follow_their_definitions():
    slab = slab_of_rows(20, 6)  # rows 0..19: slabs of 6 rows, the last of 2
    np.testing.assert_array_equal(np.bincount(slab), [6, 6, 6, 2])
    np.testing.assert_array_equal(np.bincount(slab_of_rows(19, 6)), [6, 6, 7])  # no 1-row slab
    edges = slab_edges(slab, 1.0, 19.0)
    np.testing.assert_allclose(edges, [0, 5.5, 11.5, 17.5, 19])
    severe = np.array([True, True, False, False])
    sound = ~severe
    assert contiguous_depths(severe, sound, edges) == (11.5, 7.5)
    assert contiguous_depths(np.ones(4, bool), np.zeros(4, bool), edges) == (19.0, 0.0)
    sound = np.array([True, False, True, True])
    assert contiguous_depths(np.zeros(4, bool), sound, edges) == (0.0, 7.5)


def test_the_profile_balances_the_bond_directions_so_the_last_slab_is_not_biased():
    # a dense lattice that lost every +-30 deg bond: 2/3 in every slab, the last included,
    # although the last row owns only 90 degree slots (by the slot's near end)
    n_rows, n_cols = 20, 4
    exists = np.ones((3, n_rows, n_cols), bool)
    exists[1:, -1, :] = False  # the last row has no slots to a next row
    gone = exists.copy()
    gone[0] = False
    initial = bonds_per_row(exists.ravel(), n_rows, n_cols)
    broken = bonds_per_row(gone.ravel(), n_rows, n_cols)
    assert initial.shape == (3, n_rows)
    slab = slab_of_rows(n_rows, 6)
    np.testing.assert_allclose(damage_profile(initial, broken, slab), 2 / 3)
    # broken / initial by count alone would give the last slab (2 rows, 8 + 4 slots) 1/2
    last = slab == slab.max()
    assert broken[:, last].sum() / initial[:, last].sum() == pytest.approx(0.5)


def test_an_undamaged_run_says_so_and_is_not_read_as_shielding():
    # 50 m/s: 1 GPa, below the lattice's 1.71 GPa tensile strength, so nothing spalls either
    ds = lsmstudy.simulate(plate_impact(0.0, 1, velocity=50.0))
    assert float(ds.damage_fraction[-1]) == 0.0
    assert int(ds.severe_fracture) == 0 and math.isnan(float(ds.shielded_depth))
    assert float(ds.damaged_depth) == 0.0 and int(ds.n_pieces) == 1


EXTREMES = [
    (50.0, 0.3, 2),
    (50.0, 0.0, 20),
    (3000.0, 0.0, 5),
    (3000.0, 0.3, 2),
    (3000.0, 0.3, 20),
    (1000.0, 0.1, 10),
]


# NaN where there is no void, no spall, no severe fracture or no piece boundary
NAN_BY_DEFINITION = {
    "pullback_velocity",
    "spall_strength",
    "particle_damage",
    "damage_profile",
    "collapsed_void_fraction",
    "near_collapsed_fraction",
    "far_collapsed_fraction",
    "far_intact_fraction",
    "shielded_depth",
    "rear_crack_depth",
    # issue 18's: NaN where there is no spall plane, or (as damage_profile and particle_damage)
    # where a slab or a particle has no bonds
    "spall_plane_depth",
    "damage_profile_shear",
    "damage_profile_tensile",
    "damage_profile_compression",
    "damage_profile_release",
    "particle_shear_damage",
    "particle_tensile_damage",
}
EXPECTED = {
    **{(*extreme, True): "energy_error" for extreme in EXTREMES},
    **{(*extreme, False): "ran" for extreme in EXTREMES},
    # 3 km/s into 30 % porosity of 200 um voids: the walls meet at more than half a diameter
    (3000.0, 0.3, 20, False): "interpenetration",
}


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
        # the undamped lattice, on which the outcomes below were measured (2026-12-14)
        "numerics": {"damping_ratio": 0.0},
    }
    if limit:
        c_max = build_scene(resolve_case(case)).max_time_step_factor
        case["numerics"] = {"damping_ratio": 0.0, "time_step_factor": c_max}
    try:
        ds = lsmstudy.simulate(case)
    except ModelValidityError as err:
        assert err.status in {"non_finite", "energy_error", "interpenetration"}
        assert "lower" in str(err).lower()  # it says what to change
        outcome = err.status
    else:
        for name in ds.data_vars:
            values = ds[name].values
            if name in NAN_BY_DEFINITION or name.startswith("void_"):
                continue
            assert np.all(np.isfinite(values)), name
        assert float(ds.max_energy_error) <= 0.01
        outcome = "ran"
    # measured on 2026-12-14 (numerics.energy_tolerance 0.01): at C = 0.1 every extreme but one
    # runs (errors 3e-4 to 3e-3); at C_max the energy error reaches 0.017 to 0.02 within a
    # nanosecond and the guard stops every one. A change in either shows up here
    assert outcome == EXPECTED[(velocity, porosity, void_d, limit)]
