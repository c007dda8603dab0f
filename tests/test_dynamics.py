"""Whole runs against closed-form physics (MODEL.md section 9)."""

import math

import numpy as np
import pytest
from helpers import ALUMINA_SPRINGS, TIMING, D, custom_simulation, energy_growth

import lsmstudy
from lsmstudy.model.case import CaseError, resolve_case
from lsmstudy.model.clock import TimeStepError
from lsmstudy.model.lattice import triangular_lattice
from lsmstudy.model.scene import build_scene
from lsmstudy.model.stability import max_time_step_factor, spectral_radius
from lsmstudy.run.simulation import Simulation


def elastic_flyer(**numerics):
    return {
        "material": {"preset": "alumina", "friction_coefficient": 0.0},
        "sample": {"length": 1e-3, "width": 50e-6, "particle_diameter": D},
        "drive": {"kind": "flyer", "thickness": 0.25e-3, "velocity": 20.0},
        "fracture": {"criterion": "none"},
        "numerics": numerics,
        "outputs": {"output_interval": 2e-10, "n_probes": 3},
    }


def crossing(t, f, level, start=0, rising=True):
    """Linear-interpolated time at which f crosses level (after index start)."""
    f = f[start:]
    t = t[start:]
    k = np.flatnonzero(f >= level)[0] if rising else np.flatnonzero(f < level)[0]
    return t[k - 1] + (level - f[k - 1]) / (f[k] - f[k - 1]) * (t[k] - t[k - 1]), k + start


def travelling_pulse(component, n_rows=700, width=15.0, x0=80.0):
    """A right-going Gaussian pulse (velocity with its matching strain) in a periodic strip."""
    lat = triangular_lattice(0, n_rows, 4, D)
    c = ALUMINA_SPRINGS.c_l if component == 0 else ALUMINA_SPRINGS.c_s
    xi = (lat.x - x0 * D) / (width * D)
    v = np.zeros((lat.n_particles, 2))
    v[:, component] = np.exp(-0.5 * xi**2)
    erf = np.vectorize(math.erf)
    u = -(width * D * math.sqrt(math.pi / 2) / c) * (1 + erf(xi / math.sqrt(2)))
    sim = custom_simulation(lat, v)
    (sim.x if component == 0 else sim.y)[:] += u
    return sim, lat, c


@pytest.mark.parametrize("component,tol", [(0, 0.01), (1, 0.02)])
def test_pulse_arrival_between_two_planes_gives_the_wave_speeds(component, tol):
    sim, lat, c = travelling_pulse(component)
    planes = [200 * D, 500 * D]
    members = [np.abs(lat.x - p) <= D * 1.0001 for p in planes]
    sim.recompute_forces()
    n_samples = int((planes[1] - 80 * D + 60 * D) / c / sim.scene.dt / 2)
    ts, vals = [], []
    vel = sim.vx if component == 0 else sim.vy
    for _ in range(n_samples):
        sim.advance(2)
        ts.append(sim.time)
        vals.append([vel[m].mean() for m in members])
    ts, vals = np.array(ts), np.array(vals)
    peaks = []
    for q in range(2):
        i = int(np.argmax(vals[:, q]))
        y0, y1, y2 = vals[i - 1 : i + 2, q]
        peaks.append(ts[i] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) * (ts[1] - ts[0]))
    speed = (planes[1] - planes[0]) / (peaks[1] - peaks[0])
    assert speed == pytest.approx(c, rel=tol)
    # the wrong wave speed is far outside the tolerance: the check can fail
    other = ALUMINA_SPRINGS.c_s if component == 0 else ALUMINA_SPRINGS.c_l
    assert abs(speed - other) > 10 * tol * c


@pytest.fixture(scope="module")
def flyer_run():
    return lsmstudy.simulate(elastic_flyer())


def test_symmetric_flyer_impact_plateau_duration_and_arrival(flyer_run):
    ds = flyer_run
    t, f = ds.time.values, ds.free_surface_velocity.values
    v = 20.0
    cl = float(ds.longitudinal_wave_speed)
    length, flyer = float(ds.sample_length), float(ds.flyer_thickness)
    # Arrival: the front of a step in a dispersive lattice is an Airy integral whose value at
    # x = c_L t is 1/3 of the step, so the 1/3 crossing is where the front is.
    t_arrive, _ = crossing(t, f, v / 3)
    t_up, k_up = crossing(t, f, v / 2)
    t_down, _ = crossing(t, f, v / 2, start=k_up, rising=False)
    duration = t_down - t_up
    plateau = np.median(f[(t > t_up + 0.25 * duration) & (t < t_up + 0.75 * duration)])
    assert plateau == pytest.approx(v, rel=0.02)
    assert duration == pytest.approx(2 * flyer / cl, rel=0.05)
    assert t_arrive == pytest.approx(length / cl, rel=0.02)


def test_probe_stress_and_velocity_behind_the_shock(flyer_run):
    ds = flyer_run
    ps = ds.probe_stress.isel(probe=1).values
    pv = ds.probe_velocity.isel(probe=1).values
    cl = float(ds.longitudinal_wave_speed)
    i = int(np.argmax(ps > 0.5 * ps.max()))
    window = slice(i + 20, i + 150)
    # elastic shock: particle velocity v/2, compressive stress rho c_L v/2 (compression > 0)
    assert np.median(pv[window]) == pytest.approx(10.0, rel=0.02)
    assert np.median(ps[window]) == pytest.approx(3900 * cl * 10.0, rel=0.02)
    assert ds.probe.attrs["units"] == "m"
    np.testing.assert_allclose(ds.probe.values, float(ds.sample_length) * np.arange(1, 4) / 4)


def test_elastic_energy_error_is_small_and_second_order():
    errors = {}
    for c in (0.1, 0.05):
        ds = lsmstudy.simulate(elastic_flyer(time_step_factor=c))
        errors[c] = float(ds.max_energy_error)
    assert errors[0.1] < 1e-4
    assert errors[0.1] / errors[0.05] == pytest.approx(4.0, rel=0.25)


def test_momentum_is_conserved_in_a_run_with_contacts_friction_and_rotation():
    case = elastic_flyer(rotation=True)
    case["material"]["friction_coefficient"] = 0.3
    case["numerics"]["end_time"] = 6e-8
    sim = Simulation(build_scene(resolve_case(case)))
    p0 = sim.vx.sum(), sim.vy.sum()
    sim.run()
    scale = abs(p0[0])
    assert abs(sim.vx.sum() - p0[0]) < 1e-12 * scale
    assert abs(sim.vy.sum() - p0[1]) < 1e-12 * scale
    assert sim.acc[1] > 0  # friction did act at the oblique contacts of the impact face


def two_free_particles(v=5.0, offset=0.0, **overrides):
    lat = triangular_lattice(0, 2, 1, D, periodic=False)
    lat.x[:] = [0.0, 1.5 * D]
    lat.y[:] = [0.0, offset]
    vel = np.array([[v, 0.0], [-v, 0.0]])
    no_bonds = np.zeros(lat.n_slots, np.uint8)
    return custom_simulation(
        lat, vel, contacts=True, rotation=True, bond_state=no_bonds, **overrides
    )


def head_on(factor, phase, v=500.0):
    """Relative KE error and final velocities of a head-on collision at dt = factor d/c_L."""
    sim = two_free_particles(v=v, dt=factor * D / ALUMINA_SPRINGS.c_l)
    sim.x[1] = sim.x[0] + D + 2 * v * sim.scene.dt * (3 + phase)  # contact begins mid-step
    sim.recompute_forces()
    e0 = sim.kinetic_energy()
    sim.advance(int(0.2 * D / v / sim.scene.dt))
    assert sim.x[1] - sim.x[0] > D  # apart again
    assert np.abs(sim.vy).max() < 1e-12 * v and np.abs(sim.omega).max() < 1e-12 * v / D
    return abs(sim.kinetic_energy() - e0) / e0, sim.vx.copy()


def test_head_on_contact_exchanges_velocities_and_keeps_energy():
    # Verlet's error at the kink of a one-sided spring depends on where in a step contact
    # begins and scales as (omega_c dt)^2: ~1e-4 at the default factor 0.1, below 1e-6 at 0.001
    for phase in np.linspace(0.0, 1.0, 5, endpoint=False):
        err, vx = head_on(0.001, phase)
        assert err < 1e-6
        np.testing.assert_allclose(vx, [-500.0, 500.0], rtol=1e-6)
        err, vx = head_on(0.1, phase)
        assert err < 1e-3
        np.testing.assert_allclose(vx, [-500.0, 500.0], rtol=1e-3)


def test_same_case_twice_is_bit_for_bit_identical_on_any_thread_count(monkeypatch):
    monkeypatch.setenv("LSMSTUDY_GOVERNOR", "0")  # hold 2 threads (run.threads.Governor)
    case = elastic_flyer()
    case["material"]["friction_coefficient"] = 0.3
    case["numerics"] = {"end_time": 5e-8, "rotation": True}
    a = lsmstudy.simulate(case, threads=1)
    b = lsmstudy.simulate(case, threads=1)
    c = lsmstudy.simulate(case, threads=2)
    for name in a.data_vars:
        if name in TIMING:
            continue
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
        np.testing.assert_array_equal(a[name].values, c[name].values, err_msg=name)


def test_time_step_above_the_stability_limit_is_refused_with_both_numbers():
    # the damped default's limit (zeta 0.05: 0.7956 without rotation; undamped 0.866)
    with pytest.raises(TimeStepError, match=r"0\.9 is above the stability limit 0\.7956"):
        lsmstudy.simulate(elastic_flyer(time_step_factor=0.9))


def thermal_energy_growth(factor, damping_ratio=0.0):
    lat = triangular_lattice(0, 24, 12, D)
    rng = np.random.default_rng(2)
    vel = rng.standard_normal((lat.n_particles, 2))
    c_max = max_time_step_factor(ALUMINA_SPRINGS, True, damping_ratio)
    # bypass the guard on purpose
    sim = custom_simulation(
        lat,
        vel,
        case={"numerics": {"damping_ratio": damping_ratio}},
        rotation=True,
        dt=factor * c_max * D / ALUMINA_SPRINGS.c_l,
    )
    sim.omega[:] = rng.standard_normal(lat.n_particles) * 2.0 / D
    return energy_growth(sim, 60)


def test_the_stability_limit_is_where_verlet_stops_being_stable():
    assert thermal_energy_growth(0.98) < 2.0
    assert thermal_energy_growth(1.03) > 1e3


@pytest.mark.parametrize("zeta", [0.1, 0.2, 0.5])
def test_the_damped_stability_limit_is_exact_for_the_lattice(zeta):
    # the spectral radius of damped Verlet's update (stability.py), not the single-oscillator
    # 2 (sqrt(1 + zeta^2) - zeta), which is 7 to 34 % too high here (MODEL.md section 7)
    expected = {0.1: 0.7313, 0.2: 0.6205, 0.5: 0.4007}[zeta]
    c_max = max_time_step_factor(ALUMINA_SPRINGS, True, zeta)
    assert c_max == pytest.approx(expected, abs=5e-4)
    assert c_max < 0.99 * 0.866 * 2 * (math.sqrt(1 + zeta**2) - zeta) / 2
    # the linear analysis itself: radius 1 (the zone's undamped acoustic modes) at 0.99 of the
    # limit, above 1 at 1.01
    assert spectral_radius(ALUMINA_SPRINGS, 0.99 * c_max, True, zeta) <= 1 + 1e-6
    assert spectral_radius(ALUMINA_SPRINGS, 1.01 * c_max, True, zeta) > 1.01
    assert thermal_energy_growth(0.99, zeta) < 2.0  # bounded just below the limit
    assert thermal_energy_growth(1.01, zeta) > 1e3  # growing just above it


def test_unknown_keys_and_bad_values_are_errors_naming_the_key():
    with pytest.raises(CaseError, match=r"sample\.lenght: unknown key \(did you mean 'length'"):
        lsmstudy.simulate({"sample": {"lenght": 1e-3}})
    with pytest.raises(CaseError, match=r"drive\.kind: 'plate' is not one of flyer, piston"):
        lsmstudy.simulate({"drive": {"kind": "plate"}})
    with pytest.raises(CaseError, match=r"drive\.velocity: expected a number"):
        lsmstudy.simulate({"drive": {"velocity": "fast"}})
    with pytest.raises(CaseError) as refused:
        lsmstudy.simulate({"numeric": {}})
    assert str(refused.value) == "numeric: unknown section (did you mean 'numerics'?)"


def dense_piston(**numerics):
    return {
        "sample": {"length": 0.6e-3, "width": 40e-6, "particle_diameter": D},
        "drive": {"kind": "piston", "velocity": 30.0},
        "fracture": {"criterion": "none"},
        "numerics": numerics,
        "outputs": {"output_interval": 5e-10, "n_probes": 2},
    }


def test_switched_off_features_give_the_same_answer_where_they_do_not_apply():
    base = lsmstudy.simulate(dense_piston())
    assert base.attrs["rotation"] == "false" and base.attrs["contacts"] == "false"
    rot = lsmstudy.simulate(dense_piston(rotation=True))
    con = lsmstudy.simulate(dense_piston(contacts=True))
    no_probe = dense_piston()
    no_probe["outputs"]["n_probes"] = 0
    np_ds = lsmstudy.simulate(no_probe)
    f = base.free_surface_velocity.values
    assert f.max() > 50.0  # the wave did arrive: the comparison means something
    # rotation: symmetry keeps every theta zero; only round-off separates the two
    np.testing.assert_allclose(rot.free_surface_velocity.values, f, rtol=0, atol=1e-9 * 30)
    np.testing.assert_allclose(rot.strain_energy.values, base.strain_energy.values, rtol=1e-9)
    # contacts: nothing touches, so the run is the same to the bit
    np.testing.assert_array_equal(con.free_surface_velocity.values, f)
    np.testing.assert_array_equal(np_ds.free_surface_velocity.values, f)
    assert "probe_stress" not in np_ds


def test_piston_work_closes_the_energy_budget_and_absorbing_rear_traps_momentum():
    free = lsmstudy.simulate(dense_piston())
    assert float(free.max_energy_error) < 1e-3
    assert float(free.drive_work[-1]) > 0
    case = dense_piston()
    case["sample"]["rear"] = "absorbing"
    absorbing = lsmstudy.simulate(case)
    assert float(absorbing.max_energy_error) < 1e-2
    # the run lasts 2 L / c_L: the wave reaches the rear half-way, then half the work drains
    assert float(absorbing.absorbed_energy[-1]) > 0.4 * float(absorbing.drive_work[-1])
    # a free rear doubles the particle velocity; the dashpot keeps it near the piston's
    assert free.free_surface_velocity.max() > 1.8 * 30
    assert absorbing.free_surface_velocity.max() < 1.3 * 30
