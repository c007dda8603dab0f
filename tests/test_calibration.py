"""Two failure energies (docs/model.md section 4) and ``lsmstudy calibrate`` (issue 19)."""

import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from helpers import ALUMINA, D, bond_kernel

import lsmstudy
from lsmstudy.model.case import CaseError, resolve_case
from lsmstudy.model.lattice import triangular_lattice
from lsmstudy.model.materials import Material, springs
from lsmstudy.model.scene import bond_energy, build_scene, tension_weight
from lsmstudy.model.strength import (
    energies_for,
    shear_failure_strain,
    strengths,
    tensile_failure_strain,
)

BIN = Path(sys.executable).parent / "lsmstudy"


def _lattice_and_masks():
    lat = triangular_lattice(0, 12, 8, D)
    oblique = lat.bond_exists & (np.repeat([0, 1, 1], lat.n_particles) == 1)
    return lat, oblique, lat.bond_exists & ~oblique


def _break(lat, strain, spr, e_s, weight):
    """One fracturing force evaluation of the lattice in uniaxial strain along x."""
    th = np.zeros(lat.n_particles)
    return bond_kernel(lat, lat.x * (1 + strain), lat.y, th, spr, True, None, e_s, weight=weight)[3]


# two energies far from equal: the tensile one a tenth of the shear one
G_T, G_S = 4.0, 40.0


@pytest.fixture
def two_energies(alumina_springs):
    s = alumina_springs
    return s, G_T * D / 2, G_S * D / 2


def test_compression_fails_in_shear_at_the_closed_form_whatever_the_tensile_energy(two_energies):
    """eps* = sqrt(2 E_s* / k_s) / (d sin30 cos30): E_n* plays no part (compressed bonds)."""
    s, e_n, e_s = two_energies
    lat, oblique, along_y = _lattice_and_masks()
    eps = shear_failure_strain(e_s, s)
    for weight in (e_s / e_n, 1.0, 0.05):  # the tensile energy a tenth, equal, 20 times
        assert np.all(_break(lat, -0.95 * eps, s, e_s, weight)[lat.bond_exists] == 1)
        state = _break(lat, -1.05 * eps, s, e_s, weight)
        assert np.all(state[oblique] == 2) and np.all(state[along_y] == 1)


def test_tension_fails_at_the_two_energy_closed_form(two_energies):
    """eps_t = sqrt(2 / (k_n cos^4 30 / E_n* + k_s sin^2 30 cos^2 30 / E_s*)) / d."""
    s, e_n, e_s = two_energies
    lat, oblique, along_y = _lattice_and_masks()
    eps = tensile_failure_strain(e_n, e_s, s)
    one = tensile_failure_strain(e_s, e_s, s)
    assert eps < 0.5 * one  # a tenth of the tensile energy: a much weaker lattice in tension
    w = e_s / e_n
    assert np.all(_break(lat, 0.95 * eps, s, e_s, w)[lat.bond_exists] == 1)
    state = _break(lat, 1.05 * eps, s, e_s, w)
    assert np.all(state[oblique] == 2) and np.all(state[along_y] == 1)
    # the one-energy lattice holds at that strain (the criterion does weigh E_n by w)
    assert np.all(_break(lat, 1.05 * eps, s, e_s, 1.0)[lat.bond_exists] == 1)


@pytest.mark.parametrize("d", [5e-6, 20e-6])
def test_the_strength_rule_breaks_at_the_reference_strains_at_another_d(d):
    """With the energies defined at 10 um and held by the strength rule, the kernel at d = 5
    and 20 um breaks between 0.95 and 1.05 of the 10 um lattice's two closed-form strains."""
    mat = Material("a", 3900.0, 370e9, 0.22, 30.0, 0.3, True, G_T, G_S)
    ref = springs(mat, 10e-6)
    e_n_ref, e_s_ref = G_T * 10e-6 / 2, G_S * 10e-6 / 2
    case = _case(d, tensile_fracture_energy=G_T, shear_fracture_energy=G_S)
    case["fracture"]["reference_diameter"] = 10e-6
    spr = springs(mat, d)
    e_s, _ = bond_energy(case["fracture"], mat, spr)
    w = tension_weight(case["fracture"], mat)
    lat = triangular_lattice(0, 12, 8, d)
    oblique = lat.bond_exists & (np.repeat([0, 1, 1], lat.n_particles) == 1)
    th = np.zeros(lat.n_particles)
    for eps in (-shear_failure_strain(e_s_ref, ref), tensile_failure_strain(e_n_ref, e_s_ref, ref)):
        for f, broken in ((0.95, False), (1.05, True)):
            x = lat.x * (1 + f * eps)
            state = bond_kernel(lat, x, lat.y, th, spr, True, None, e_s, weight=w)[3]
            assert np.all(state[oblique] == (2 if broken else 1)), (d, eps, f)


def test_a_preset_with_its_own_reference_diameter_holds_it_under_auto():
    from lsmstudy.model.scene import reference_diameter

    mat = Material("a", 3900.0, 370e9, 0.22, 30.0, 0.3, True, G_T, G_S, 10e-6)
    assert reference_diameter({"reference_diameter": "auto"}, mat, 5e-6) == 10e-6
    assert reference_diameter({"reference_diameter": 20e-6}, mat, 5e-6) == 20e-6
    plain = Material("a", 3900.0, 370e9, 0.22, 30.0, 0.3)
    assert reference_diameter({"reference_diameter": "auto"}, plain, 5e-6) == 5e-6


def test_one_energy_fixes_the_ratio_and_two_free_it(alumina_springs):
    s = alumina_springs
    e = ALUMINA.fracture_energy * D / 2
    shear, tension = strengths(e, e, s)
    assert shear / tension == pytest.approx(math.sqrt(1 + 3 * s.k_n / s.k_s), rel=1e-12)
    assert shear / tension == pytest.approx(math.sqrt(26), rel=0.01)  # nu = 0.22 (issue 19)
    assert shear == pytest.approx(8.7e9, rel=0.01)  # docs/accuracy.md's 8.7 GPa at 10 um
    assert tension == pytest.approx(1.71e9, rel=0.01)  # docs/model.md's 1.71 GPa
    # the inverse: any pair below the shear stress, back to its energies
    e_n, e_s = energies_for(11.2e9, 0.5e9, s)
    assert strengths(e_n, e_s, s) == pytest.approx((11.2e9, 0.5e9), rel=1e-12)
    with pytest.raises(ValueError, match="out of reach"):
        energies_for(2e9, 2.1e9, s)  # tension past the shear stress: E_s* alone breaks it


def _case(d, **material):
    return resolve_case({
        "material": {"preset": "alumina", **material},
        "sample": {"length": 40 * d, "width": 4 * d, "particle_diameter": d},
        "drive": {"thickness": 10 * d},
    })  # fmt: skip


@pytest.mark.parametrize("rule", ["auto", "held"])
def test_both_strengths_scale_with_d_as_the_rule_says(rule):
    """griffith auto: both as d^(-1/2); a fixed reference diameter: both the same at any d."""
    out = {}
    for d in (5e-6, 10e-6, 20e-6):
        case = _case(d, tensile_fracture_energy=G_T, shear_fracture_energy=G_S)
        if rule == "held":
            case["fracture"]["reference_diameter"] = 10e-6
        mat = Material("a", 3900.0, 370e9, 0.22, 30.0, 0.3, True, G_T, G_S)
        spr = springs(mat, d)
        e_s, _ = bond_energy(case["fracture"], mat, spr)
        e_n = e_s / tension_weight(case["fracture"], mat)
        out[d] = strengths(e_n, e_s, spr)
    for k in (0, 1):
        slope = math.log(out[20e-6][k] / out[5e-6][k]) / math.log(4)
        assert slope == pytest.approx(-0.5 if rule == "auto" else 0.0, abs=1e-9)


def test_the_keys_reach_the_scene_and_the_record():
    d = 10e-6
    sc = build_scene(_case(d, tensile_fracture_energy=G_T, shear_fracture_energy=G_S))
    assert sc.tension_weight == pytest.approx(G_S / G_T)
    target = sc.bond_energy_limit[np.isfinite(sc.bond_energy_limit)]
    assert np.all(target == pytest.approx(G_S * d / 2))
    used = sc.used()
    assert used["fracture.tensile_bond_energy"] == pytest.approx(G_T * d / 2)
    assert used["material.tensile_fracture_energy"] == G_T
    # one energy given: the other is G_c
    sc = build_scene(_case(d, tensile_fracture_energy=G_T))
    assert sc.tension_weight == pytest.approx(ALUMINA.fracture_energy / G_T)
    with pytest.raises(CaseError, match="griffith"):
        resolve_case({
            "material": {"tensile_fracture_energy": 3.0},
            "fracture": {"criterion": "strain"},
        })  # fmt: skip


def test_equal_energies_give_the_one_energy_run_to_the_bit():
    """Setting both energies to G_c changes no bit of a fracturing run (the weight is 1)."""
    base = {
        "sample": {"length": 0.2e-3, "width": 60e-6, "particle_diameter": 10e-6},
        "drive": {"thickness": 60e-6, "velocity": 900.0},
        "voids": {"porosity": 0.1, "diameter": 30e-6},
        "numerics": {"end_time": 3e-8},
        "outputs": {"n_probes": 2},
    }
    a = lsmstudy.simulate(base, threads=1)
    g = ALUMINA.fracture_energy
    same = {**base, "material": {"tensile_fracture_energy": g, "shear_fracture_energy": g}}
    b = lsmstudy.simulate(same, threads=1)
    assert float(a["damage_fraction"].values[-1]) > 0.05  # it does fracture
    skip = {"wall_time", "loop_time", "compile_time", "particle_steps_per_second"}
    for name in a.data_vars:
        if name not in skip:
            assert np.array_equal(a[name].values, b[name].values, equal_nan=True), name


MATERIAL = """
[material]
name = "alumina_test"
density = 3984.0
youngs_modulus = 370e9
poisson_ratio = 0.22
fracture_energy = 30.0

[calibrate]
reference_diameter = 10e-6
ladder = 5
tolerance = 0.03
max_rounds = 2

[calibrate.targets]
elastic_limit = 11.2e9
spall_strength = 0.5e9
longitudinal_speed = 10.3e3

[calibrate.sources]
elastic_limit = "Ahrens, Gust and Royce (1968)"
"""


# over 60 s on a loaded machine (43 s quiet, 91 s loaded; 2026-12-25): every stage of a calibration
# on the platform, then a rerun that must run nothing
@pytest.mark.slow
def test_calibrate_meets_its_targets_on_a_small_ladder_and_resumes(tmp_path):
    path = tmp_path / "alumina.toml"
    path.write_text(MATERIAL)
    run = subprocess.run(
        [str(BIN), "calibrate", str(path), "--workers", "2"], capture_output=True, text=True
    )
    assert run.returncode == 0, run.stdout + run.stderr
    out = tmp_path / "results" / "alumina" / "calibrate"
    res = json.loads((out / "calibration.json").read_text())
    for key in ("elastic_limit", "spall_strength", "longitudinal_speed"):
        assert res["lattice"][key] == pytest.approx(res["targets"][key], rel=0.05), key
    assert res["converged"]
    assert "Ahrens" in (out / "calibration.md").read_text()
    assert (out / "fit.png").stat().st_size > 10_000
    # the preset, pasted into a case, gives the fitted bond limits
    preset = tomllib.loads((out / "preset.toml").read_text())
    case = resolve_case({
        **preset, "sample": {"length": 0.4e-3, "width": 40e-6},
        "drive": {"thickness": 0.1e-3},
    })  # fmt: skip
    used = build_scene(case).used()
    assert used["fracture.bond_energy"] == pytest.approx(res["shear_fracture_energy"] * 5e-6)
    assert used["fracture.tensile_bond_energy"] == pytest.approx(
        res["tensile_fracture_energy"] * 5e-6
    )
    # the fitted preset holds the targets by construction of the fit: rerun, nothing runs again
    again = subprocess.run(
        [str(BIN), "calibrate", str(path), "--workers", "2"], capture_output=True, text=True
    )
    assert again.returncode == 0
    assert "cases to run" not in again.stdout
    assert json.loads((out / "calibration.json").read_text())["lattice"] == res["lattice"]


def test_a_bad_material_file_gets_a_message(tmp_path):
    bad = {
        "calibrate.targets.spall_strength": MATERIAL.replace("spall_strength = 0.5e9\n", ""),
        "calibrate.ladder": MATERIAL.replace("ladder = 5", "ladder = 2"),
        "calibrate.colour": MATERIAL.replace("ladder = 5", "colour = 5"),
        "calibrate.spall_stress_ratio": MATERIAL.replace(
            "max_rounds = 2", "max_rounds = 2\nspall_stress_ratio = 40.0"
        ),
        "out of reach": MATERIAL.replace("spall_strength = 0.5e9", "spall_strength = 12e9"),
    }
    for what, text in bad.items():
        path = tmp_path / "m.toml"
        path.write_text(text)
        run = subprocess.run([str(BIN), "calibrate", str(path)], capture_output=True, text=True)
        assert run.returncode == 2, (what, run.stdout, run.stderr)
        assert what in run.stderr, (what, run.stderr)
