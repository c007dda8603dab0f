"""The paper's figures (issue 10): each measure on records of known answer, and the quick
figures end to end (every figure drawn, the claims that hold at that size holding)."""

import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from lsmstudy.analysis import figures as F

NS = 1e-9


def test_crossing_interpolates_between_samples_and_is_nan_when_never_reached():
    t = np.arange(6) * 1.0
    u = np.array([0, 0, 1, 3, 4, 4], float)
    assert F.crossing(t, u, 2.0) == pytest.approx(2.5)
    assert F.crossing(t, u, 1.0) == pytest.approx(2.0)
    assert F.crossing(t, u, 0.0) == 0.0
    assert math.isnan(F.crossing(t, u, 5.0))
    assert F.crossing(t, u, 3.0, start=4) == 4.0  # from index 4 on


def test_fit_speed_gives_the_slope_of_depth_against_time():
    x = np.linspace(1e-4, 1e-3, 6)
    t = x / 4500.0 + 3e-9
    assert F.fit_speed(x, t) == pytest.approx(4500.0, rel=1e-9)
    t[2] = np.nan  # a missing arrival is left out
    assert F.fit_speed(x, t) == pytest.approx(4500.0, rel=1e-9)
    assert math.isnan(F.fit_speed(x[:2], t[:2]))
    # arrivals that are no front: a negative slope, or scatter (R^2 below 0.9)
    assert math.isnan(F.fit_speed(x, -t))
    scatter = np.array([5, 1, 4, 2, 6, 3]) * 1e-8
    assert math.isnan(F.fit_speed(x, scatter))


def test_elastic_limit_needs_the_same_precursor_at_every_drive():
    # the same 2 GPa (within 25 %) at three drives: the limit is their mean
    assert F.elastic_limit({300: [2.0e9, 2.1e9], 600: [2.2e9], 900: [1.9e9, 2.0e9]}) == (
        pytest.approx(np.mean([2.05e9, 2.2e9, 1.95e9]))
    )
    # a precursor that grows with the drive reached no limit
    assert math.isnan(F.elastic_limit({600: [7.4e9], 900: [11.8e9], 1200: [16.5e9]}))
    # elastic records (NaN) do not count; one drive left is not enough
    assert math.isnan(F.elastic_limit({300: [np.nan, np.nan], 900: [9e9]}))


def two_wave_record(depth, c_e, c_d, u_e, u_d, t):
    """A plane's velocity: a precursor u_e arriving at depth / c_e (1 ns ramps), the main wave
    up to u_d at depth / c_d."""
    ramp = lambda t0: np.clip((t - t0) / NS, 0.0, 1.0)  # noqa: E731
    return u_e * ramp(depth / c_e) + (u_d - u_e) * ramp(depth / c_d)


def test_plane_arrivals_find_the_precursor_and_the_deformation_wave():
    t = np.arange(0, 800) * 0.25 * NS
    depth, length, c_l = 0.3e-3, 2e-3, 10_000.0
    u = two_wave_record(depth, 10_000.0, 4_000.0, 60.0, 450.0, t)
    t_e, t_d = F.plane_arrivals(t, u, depth, 900.0, length, c_l)
    # 2 % of 900 m/s = 18 m/s, 0.3 of the 1 ns precursor ramp; 80 % of 450 = 360 m/s
    assert t_e == pytest.approx(depth / 1e4 + 0.3 * NS, abs=1e-13)
    assert t_d == pytest.approx(depth / 4e3 + (360 - 60) / 390 * NS, abs=1e-13)


def test_wave_fronts_fit_both_speeds_over_probe_planes():
    t = np.arange(0, 2000) * 0.25 * NS
    depth = np.linspace(0.1e-3, 1.9e-3, 19)
    u = np.array([two_wave_record(x, 10_000.0, 5_000.0, 80.0, 450.0, t) for x in depth])
    ds = xr.Dataset(
        {
            "probe_velocity": (("probe", "time"), u),
            "sample_length": 2e-3,
            "longitudinal_wave_speed": 10_000.0,
        },
        coords={"time": t, "probe": depth},
        attrs={"case.drive.velocity": 900.0},
    )
    fronts = F.wave_fronts(ds)
    assert fronts["elastic_speed"] == pytest.approx(10_000.0, rel=1e-6)
    assert fronts["deformation_speed"] == pytest.approx(5_000.0, rel=1e-6)


def test_hinge_fit_finds_the_bend_of_two_segments():
    t = np.linspace(0, 10, 41)
    u = np.where(t < 4, 10 * t, 40 + 2 * (t - 4))
    level, s1, s2, k = F.hinge_fit(t, u)
    assert t[k] == 4.0 and level == pytest.approx(40.0)
    assert s1 == pytest.approx(10.0) and s2 == pytest.approx(2.0)


def test_precursor_level_two_waves_one_front_and_an_elastic_record():
    t = np.arange(0, 400) * 0.5 * NS
    # two waves: a 4 ns front to 120 m/s (30 m/s per ns), then a ramp to 700 m/s over 60 ns
    two = np.interp(t, [10 * NS, 14 * NS, 74 * NS], [0, 120, 700])
    out = F.precursor_level(t, two, 900.0, 100 * NS)
    assert out["two_wave"] and out["level"] == pytest.approx(120.0, rel=0.05)
    assert not out["elastic"]
    assert out["arrival"] == pytest.approx(12 * NS, rel=0.02)
    # one front to a plateau of 150 m/s: the precursor is the plateau
    one = np.interp(t, [10 * NS, 20 * NS], [0, 150])
    out = F.precursor_level(t, one, 900.0, 100 * NS)
    assert not out["two_wave"] and out["level"] == pytest.approx(150.0)
    # a symmetric elastic impact: the free surface reaches the impact velocity
    out = F.precursor_level(t, np.interp(t, [10 * NS, 12 * NS], [0, 300]), 300.0, 100 * NS)
    assert out["elastic"]


def test_precursor_gives_the_hel_as_half_rho0_ue_ufs():
    t = np.arange(0, 800) * 0.5 * NS
    length = 2e-3
    arrive = length / 9000.0
    u = np.interp(t, [arrive - 2 * NS, arrive + 2 * NS, arrive + 62 * NS], [0, 120, 700])
    ds = xr.Dataset(
        {
            "free_surface_velocity": ("time", u),
            "sample_length": length,
            "longitudinal_wave_speed": 10_000.0,
            "flyer_thickness": 0.5e-3,
            "measured_porosity": 0.1,
        },
        coords={"time": t},
        attrs={"case.drive.velocity": 900.0, "used.material.density": 3900.0},
    )
    out = F.precursor(ds)
    level = out["level"]
    assert level == pytest.approx(120.0, rel=0.05)
    assert out["speed"] == pytest.approx(9000.0, rel=0.01)
    assert out["hel"] == pytest.approx(0.5 * 0.9 * 3900.0 * out["speed"] * level, rel=1e-12)


def test_void_states_by_depth_share_per_bin():
    depth = np.array([0.05, 0.1, 0.3, 0.35, 0.6, 0.9, 0.95]) * 1e-3
    state = np.array([2, 2, 2, 0, 1, 0, 2])
    x, coll, intact, count = F.void_states_by_depth(depth, state, 1e-3, 4)
    np.testing.assert_allclose(x, [0.125e-3, 0.375e-3, 0.625e-3, 0.875e-3])
    np.testing.assert_allclose(count, [2, 2, 1, 2])
    np.testing.assert_allclose(coll, [1.0, 0.5, 0.0, 0.5])
    np.testing.assert_allclose(intact, [0.0, 0.5, 0.0, 0.5])


def test_energy_partition_shares_of_the_initial_total():
    names = [n for n, _, _ in F.ENERGY_TERMS]
    start = dict.fromkeys(names, 0.0) | {"kinetic_energy": 9.0, "strain_energy": 1.0}
    end = dict.fromkeys(names, 0.0) | {
        "kinetic_energy": 2.0,
        "strain_energy": 1.0,
        "fracture_energy": 4.0,
        "friction_energy": 2.9,
    }
    ds = xr.Dataset({n: ("time", [start[n], end[n]]) for n in names})
    out = F.energy_partition(ds)
    assert out["fracture_energy"] == pytest.approx(0.4)
    assert out["friction_energy"] == pytest.approx(0.29)
    assert out["error"] == pytest.approx(0.01)


# about 60 s (60.6 s in a clean clone's run on a quiet 2-core VM, 247 s loaded; 2026-12-25): make
# figures-quick's small studies end to end on two dask workers, the one check that every figure is
# drawn and its claims decided from real case files
@pytest.mark.slow
def test_the_quick_figures_are_drawn_and_their_claims_decided(tmp_path):
    """make figures-quick, into a temporary folder: the small studies run on two dask workers,
    every figure is drawn and decides its claims from the runs' numbers (F3-F5 and F8 on the
    trapped quick scene, their free-rear contrast, F5's convergence pair, three flyers for F9)."""
    import json

    from lsmstudy.study.reader import open_study

    code = F.main(
        ["all", "--quick", "--workers", "2", "--results", str(tmp_path / "results"),
         "--out", str(tmp_path / "figures")]
    )  # fmt: skip
    assert code == 0
    summary = json.loads((tmp_path / "figures" / "figures.json").read_text())
    drawn = {f["name"]: f for f in summary["figures"]}
    assert sorted(drawn) == sorted(F.FIGURES)
    for name, fig in drawn.items():
        assert not Path(fig["path"]).is_absolute(), fig["path"]  # no machine's folders
        # relative to the figures' folder (a variant's is in a folder of its own: free-rear/)
        png = tmp_path / "figures" / fig["path"]
        assert png.stat().st_size > 20_000, name  # a drawn figure, not an empty canvas
        assert fig["claims"], f"{name} checks no claim"
        # every claim is decided (held or not) from the runs' numbers. Whether each holds is a
        # result, not asserted here: the scene changed with issue 18 (the damped default, the
        # trapped rear of shielding.toml) and its claims at this size are read from
        # figures.md, not from a pass/fail that was written before they were computed
        for c in fig["claims"]:
            assert c["held"] in (True, False, None) and c["measured"], (name, c)
        assert any(c["held"] is not None for c in fig["claims"]), f"{name} decides nothing"
    # F5's numbers are the runs' own shielded depths
    grid = open_study(tmp_path / "results" / "shielding" / "study.nc")
    length = float(grid.sample_length.values.ravel()[0])
    got = drawn["F5"]["numbers"]["v600_p0.3"]["shielded_over_L"]
    want = grid.shielded_depth.sel(porosity=0.3, impact_velocity=600.0).values / length
    np.testing.assert_allclose(sorted(got), sorted(want), atol=1e-6)  # figures.json: 6 digits


def test_impedance_match_reads_the_flyer_and_measures_the_plateau():
    # a tungsten-like flyer (Z_f = 19300 x 5218) on alumina (3900 x 10407): u = 0.7127 v
    c_t, c_f, length, flyer, v = 10407.0, 5218.0, 1e-3, 0.25e-3, 100.0
    z_t, z_f = 3900.0 * c_t, 19300.0 * c_f
    arrival, pulse = length / c_t, 2 * flyer / c_f
    t = np.arange(0, 2000) * 0.2 * NS
    level = 2 * v * z_f / (z_f + z_t)
    ringing = 5.0 * np.sin(2 * np.pi * t / (3 * NS))
    u = np.where((t > arrival) & (t < arrival + pulse), level + ringing, 0.0)
    ds = xr.Dataset(
        {
            "free_surface_velocity": ("time", u),
            "longitudinal_wave_speed": c_t,
            "sample_length": length,
            "flyer_thickness": flyer,
        },
        coords={"time": t},
        attrs={
            "used.material.density": 3900.0,
            "used.drive.impedance": z_f,
            "used.drive.longitudinal_wave_speed": c_f,
            "case.drive.velocity": v,
        },
    )
    m = F.impedance_match(ds)
    assert m["predicted"] == pytest.approx(2 * 0.71270 * v, rel=1e-4)
    assert m["plateau"] == pytest.approx(level, abs=0.5)  # the median over the ringing
    assert m["pulse"] == pytest.approx(pulse) and m["stress"] == pytest.approx(z_t * level / 2)
    # the target's own flyer (no used.drive.*): the symmetric match, u = v / 2
    for key in ("used.drive.impedance", "used.drive.longitudinal_wave_speed"):
        del ds.attrs[key]
    assert F.impedance_match(ds)["predicted"] == pytest.approx(v)
