"""lsmstudy converge (issue 9): the expansion, the formulas of the table, errors that fall as
theory says, and a quick run of the command itself."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import lsmstudy
from lsmstudy.analysis import converge as cv
from lsmstudy.run.dataset import write_netcdf
from lsmstudy.study.spec import case_id

BIN = Path(sys.executable).parent / "lsmstudy"

TINY = """
[study]
name = "tiny"
[sample]
length = 0.2e-3
width = 0.08e-3
particle_diameter = 10e-6
[drive]
thickness = 0.05e-3
velocity = 300.0
[voids]
porosity = 0.1
diameter = 40e-6
[outputs]
n_probes = 1
[converge]
particles_per_void = [2.83, 5.66]
conventions = ["griffith", "strength"]
time_step_factor = [0.2]
voids_across = [2, 3]
width_seeds = 2
seeds = 3
[[converge.tolerance]]
name = "loose"
fs_l2 = 0.5
shielded_depth = 0.5
"""


def plan_of(tmp_path, text=TINY, name="tiny.toml"):
    path = tmp_path / name
    path.write_text(text)
    return cv.load_plan(path)


def run_serially(plan):
    """The plan's cases one after the other in this process, into the study's files (the
    platform's own path, dask, is the CLI test's)."""
    plan.study.cases_dir.mkdir(parents=True, exist_ok=True)
    for c in plan.study.cases:
        if not plan.study.case_file(c.id).exists():
            write_netcdf(lsmstudy.simulate(c.case, threads=1), plan.study.case_file(c.id))


def test_the_expansion_varies_one_lever_at_a_time_and_shares_the_base(tmp_path):
    plan = plan_of(tmp_path)
    base_id = case_id(plan.base)
    groups = {}
    for r in plan.runs:
        groups.setdefault(r.group, []).append(r)
    # the base's own level (4 per void, C = 0.1, 2 voids across, seed 0) joins each lever
    levels = lambda g: [r.level[0] for r in groups[g]]  # noqa: E731
    assert levels("particles_per_void (griffith)") == [2.83, 4.0, 5.66]
    assert levels("time_step_factor") == [0.1, 0.2]
    assert sorted(set(levels("voids_across"))) == [2.0, 3.0]
    for g in ("particles_per_void (griffith)", "particles_per_void (strength)", "time_step_factor"):
        base_runs = [r for r in groups[g] if r.base]
        assert len(base_runs) == 1 and base_runs[0].case_id == base_id
    assert [r.case_id for r in groups["seeds"]][0] == base_id
    # each case once, however many levers share it
    ids = [c.id for c in plan.study.cases]
    assert len(ids) == len(set(ids)) == len({r.case_id for r in plan.runs})
    case = {c.id: c.case for c in plan.study.cases}
    fine = next(r for r in groups["particles_per_void (strength)"] if r.reference)
    assert fine.level == (5.66,)
    assert case[fine.case_id]["sample"]["particle_diameter"] == pytest.approx(40e-6 / 5.66)
    # the strength convention holds the base lattice's strength: d_ref = the base d
    assert case[fine.case_id]["fracture"]["reference_diameter"] == 10e-6
    plain = next(r for r in groups["particles_per_void (griffith)"] if r.reference)
    assert case[plain.case_id]["fracture"]["reference_diameter"] == "auto"
    wide = [r for r in groups["voids_across"] if r.level == (3.0,)]
    assert [r.seed for r in wide] == [0, 1]
    assert all(case[r.case_id]["sample"]["width"] == pytest.approx(120e-6) for r in wide)
    # the same file expands to the same ids (resume)
    assert [c.id for c in plan_of(tmp_path).study.cases] == ids


@pytest.mark.parametrize(
    "edit, key",
    [
        ("particles_per_void = [2.83, 5.66]", "converge.particles_per_voids"),
        ('conventions = ["griffith", "strength"]', "converge.conventions"),
        ("fs_l2 = 0.5", "converge.tolerance[0].fs_l3"),
    ],
)
def test_a_bad_convergence_file_names_the_key(tmp_path, edit, key):
    bad = {
        "converge.particles_per_voids": "particles_per_voids = [2.83, 5.66]",
        "converge.conventions": 'conventions = ["griffith", "strain-ish"]',
        "converge.tolerance[0].fs_l3": "fs_l3 = 0.5",
    }[key]
    with pytest.raises(cv.ConvergeError, match=key.replace("[", r"\[").replace("]", r"\]")):
        plan_of(tmp_path, TINY.replace(edit, bad))


def test_richardson_and_the_observed_order_recover_a_known_expansion():
    h = np.array([0.4, 0.2, 0.1, 0.05])
    f = 3.0 + 0.7 * h**2
    f0, p = cv.richardson(list(h), list(f))
    assert f0 == pytest.approx(3.0, rel=1e-12) and p == pytest.approx(2.0, rel=1e-12)
    err = np.abs(f - f[-1])
    # the error against the finest level is a h^2 - a h_f^2: its slope tends to 2 from above
    assert 2.0 < cv.observed_order(h[:-1], err[:-1]) < 2.3
    assert cv.observed_order(h, 0.3 * h**1.5) == pytest.approx(1.5, rel=1e-12)
    # not in a constant ratio, or not monotone: no extrapolation
    assert math.isnan(cv.richardson([0.4, 0.2, 0.15], [1.0, 0.9, 0.8])[0])
    assert math.isnan(cv.richardson([0.4, 0.2, 0.1], [1.0, 0.9, 0.95])[0])
    assert math.isnan(cv.observed_order(np.array([0.1]), np.array([1.0])))


def test_relative_l2_and_the_scalar_errors():
    t = np.linspace(0, 1, 2001)
    ref = np.sin(np.pi * t)
    # int_0^1 (0.1 sin)^2 / int_0^1 sin^2 = 0.01
    assert cv.relative_l2(t, 1.1 * ref, t, ref, 1.0) == pytest.approx(0.1, rel=1e-9)
    coarse = t[::50]  # interpolated onto the reference's samples
    assert cv.relative_l2(coarse, np.sin(np.pi * coarse), t, ref, 1.0) < 2e-3
    assert cv.relative_l2(t, ref + (t > 0.5), t, ref, 0.5) == pytest.approx(0.0, abs=1e-3)
    m_ref = {"fs_peak": 200.0, "transit": 5e-8, "length": 1e-3}
    assert cv.scalar_error("shielded_depth", 0.2e-3, 0.25e-3, m_ref) == pytest.approx(0.05)
    assert cv.scalar_error("fs_peak", 190.0, 200.0, m_ref) == pytest.approx(0.05)
    assert cv.scalar_error("fs_arrival", 6e-8, 5e-8, m_ref) == pytest.approx(0.2)
    assert cv.scalar_error("shielded_depth", math.nan, math.nan, m_ref) == 0.0
    assert cv.scalar_error("shielded_depth", math.nan, 1e-4, m_ref) == 1.0
    assert cv.scalar_error("energy_error", 3e-4, 1e-5, m_ref) == 3e-4


def test_pareto_front():
    cost = np.array([1.0, 2.0, 3.0, 4.0, 5.0, np.nan])
    err = np.array([0.5, 0.6, 0.2, 0.2, 0.01, 0.0])
    assert list(cv.pareto_front(cost, err)) == [0, 2, 4]


def test_the_recommendation_adds_the_bases_other_lever_errors():
    import xarray as xr

    outputs = list(cv.OUTPUTS)
    k = outputs.index("fs_l2")
    # group a: levels 1 (base), 2, 3 (ref); group b: levels base, ref
    err = np.zeros((5, len(outputs)))
    err[:, k] = [0.02, 0.005, 0.0, 0.01, 0.0]
    table = xr.Dataset(
        {
            "error": (("row", "output"), err),
            "particle_steps": ("row", [10.0, 40.0, 160.0, 10.0, 20.0]),
            "wall_time": ("row", [1.0, 4.0, 16.0, 1.0, 2.0]),
            "group_name": ("row", np.array(["a", "a", "a", "b", "b"], dtype=object)),
            "group_levers": ("group", np.array(["a", "b"], dtype=object)),
            "level": ("row", np.array(["1", "2", "3", "base", "fine"], dtype=object)),
            "case_id": ("row", np.array(list("vwxvz"), dtype=object)),
            "is_reference": ("row", [0, 0, 1, 0, 1]),
            "is_base": ("row", [1, 0, 0, 1, 0]),
        },
        coords={"output": outputs, "group": ["a", "b"]},
    )
    tol = [{"name": "t", "limits": {"fs_l2": 0.016}}]
    rec = cv.recommend(table, tol)[0]
    # the base (0.02 in a) fails; a = 2 meets it with b's base error: 0.005 + 0.01
    best = rec["best"]["griffith"]
    assert best["level"] == "2" and best["group"] == "a"
    assert best["estimated_total"]["fs_l2"] == pytest.approx(0.015)
    assert rec["per_lever"]["b"]["level"] == "base"
    tight = cv.recommend(table, [{"name": "t", "limits": {"fs_l2": 0.012}}])[0]
    assert tight["best"]["griffith"] is None  # 0.005 + 0.01 > 0.012: nothing meets it
    assert tight["per_lever"]["a"]["level"] == "2"


def elastic(tmp_path, name, converge):
    text = f"""
[study]
name = "{name}"
[sample]
length = 0.3e-3
width = 0.08e-3
particle_diameter = 10e-6
[drive]
thickness = 0.1e-3
velocity = 20.0
[voids]
diameter = 40e-6
[fracture]
criterion = "none"
[numerics]
end_time = 60e-9
# the undamped lattice (the numbers below were measured on it, 2026-12-14): with the damped
# default the front rises in about 7 ns (docs/model.md section 3), inside the precursor
# measure's window (0.05-0.25 of a 29 ns transit of this 0.3 mm sample), which then reads the
# rise, not the plateau (6.8 % low at 8 particles per void, measured 2026-12-17)
damping_ratio = 0.0
[outputs]
n_probes = 0
# the interval the numbers were measured with (1/400 of the end; the auto interval is at least
# d / c_L since issue 22, and a sampled maximum, energy_error_max, depends on its sampling)
output_interval = 0.15e-9
[converge]
{converge}
"""
    plan = plan_of(tmp_path, text, f"{name}.toml")
    run_serially(plan)
    return plan, cv.build_table(plan)


def group_rows(table, group):
    return np.flatnonzero(table["group_name"].values == group)


def test_the_energy_error_is_second_order_in_dt(tmp_path):
    plan, table = elastic(tmp_path, "dt", "time_step_factor = [0.05, 0.2]")
    k = list(table["output"].values).index("energy_error")
    g = list(table["group"].values).index("time_step_factor")
    rows = group_rows(table, "time_step_factor")
    e = table["value"].values[rows, k]
    assert np.all(np.diff(e) > 0)  # C = 0.05, 0.1, 0.2
    # the end of the run's error: velocity Verlet is second order (MODEL.md section 7)
    assert float(table["observed_order"].values[g, k]) == pytest.approx(2.0, abs=0.3)
    # the largest error of the run, at the impact's first nanosecond (the contact's kink,
    # docs/accuracy.md), falls only as dt: measured, not hidden
    k_max = list(table["output"].values).index("energy_error_max")
    assert float(table["observed_order"].values[g, k_max]) == pytest.approx(1.2, abs=0.3)


@pytest.mark.slow
def test_the_elastic_plateau_converges_with_d(tmp_path):
    plan, table = elastic(tmp_path, "d", "particles_per_void = [2, 8]")
    names = list(table["output"].values)
    rows = group_rows(table, "particles_per_void (griffith)")  # 2, 4, 8 per 40 um void
    precursor = table["value"].values[rows, names.index("fs_precursor")]
    # the plateau of a symmetric elastic impact is the flyer's velocity (MODEL.md section 9)
    miss = np.abs(precursor - 20.0) / 20.0
    assert miss[-1] < 0.02 and np.all(np.diff(miss) < 0)
    g = list(table["group"].values).index("particles_per_void (griffith)")
    # measured (2026-12-14): 0.18, 0.041 against the finest, order 2.1
    plateau = table["error"].values[rows, names.index("fs_precursor")]
    assert plateau[0] > plateau[1] > 0 == plateau[2]
    assert table["observed_order"].values[g, names.index("fs_precursor")] > 1.5
    # the whole record (its dispersive rise and ringing) converges too, more slowly
    err = table["error"].values[rows, names.index("fs_l2")]
    assert err[0] > err[1] > 0 == err[2]


@pytest.mark.slow
def test_the_converge_command_runs_reports_and_resumes(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    run = lambda *a: subprocess.run([str(BIN), "converge", *a], capture_output=True, text=True)  # noqa: E731
    plan = run(str(path), "--plan")
    assert plan.returncode == 0, plan.stderr
    assert "particles_per_void (strength): 3 runs" in plan.stdout
    out = run(str(path), "--workers", "1", "--threads", "1")
    assert out.returncode == 0, out.stderr + out.stdout
    assert "tolerance set 'loose'" in out.stdout and "strength: " in out.stdout
    folder = tmp_path / "results" / "tiny"
    n_cases = len(cv.load_plan(path).study.cases)
    assert len(list((folder / "cases").glob("*.nc"))) == n_cases
    assert (folder / "study.nc").exists()
    report = folder / "converge"
    for name in ("converge.nc", "converge.md", "error_cost.png", "pareto.png"):
        assert (report / name).stat().st_size > 0, name
    rec = json.loads((report / "recommendation.json").read_text())
    assert rec[0]["name"] == "loose" and set(rec[0]["best"]) == {"griffith", "strength"}
    from lsmstudy.run.dataset import open_dataset

    table = open_dataset(report / "converge.nc")
    assert set(table["status"].values) == {"ok"}
    # measured on the worker (-1: not measured); a case that fits in what its worker already
    # holds grows it by nothing
    assert np.all(table["peak_memory"].values >= 0) and np.any(table["peak_memory"].values > 0)
    assert table["seed_standard_error"].sizes["n_seeds"] == 2  # 2 and 3 seeds
    md = (report / "converge.md").read_text()
    assert "particles_per_void (strength)" in md and "standard error" in md
    again = run(str(path), "--workers", "1")  # resumes: nothing left to run
    assert again.returncode == 0
    assert f"{n_cases} of {n_cases} cases already done" in again.stdout
    # the document step of make accuracy: placeholders filled, figures copied beside it
    template = tmp_path / "doc.md.in"
    template.write_text("# A\n{{summary}}\n{{table tiny}}\n{{recommendation tiny}}\n"
                        "{{figure tiny pareto}}\n{{commands}}\n")  # fmt: skip
    doc = tmp_path / "doc.md"
    made = subprocess.run(
        [
            sys.executable,
            "-m",
            "lsmstudy.analysis.converge",
            "document",
            str(template),
            str(doc),
            str(path),
        ],
        capture_output=True,
        text=True,
    )
    assert made.returncode == 0, made.stderr
    text = doc.read_text()
    assert "{{" not in text and "| tiny | particles_per_void (strength) |" in text
    assert "![tiny: Pareto front](doc/tiny-pareto.png)" in text
    assert (tmp_path / "doc" / "tiny-pareto.png").stat().st_size > 0


def test_a_combinations_total_error_adds_its_references_own_errors():
    import xarray as xr

    outputs = list(cv.OUTPUTS)
    k = outputs.index("damage_fraction")
    # lever p: 1 (base), 2 (ref); lever q: 1 (base), 0.5 (ref); combination p x q on 1..2 x 1
    groups = ["p", "p", "q", "q", "p x q", "p x q"]
    levels = ["1", "2", "1", "0.5", "1, 1", "2, 1"]
    err = np.zeros((6, len(outputs)))
    err[:, k] = [0.1, 0.0, 0.02, 0.0, 0.05, 0.0]
    table = xr.Dataset(
        {
            "error": (("row", "output"), err),
            "group_name": ("row", np.array(groups, dtype=object)),
            "group_levers": ("group", np.array(["p", "q", "p,q"], dtype=object)),
            "level": ("row", np.array(levels, dtype=object)),
            "is_reference": ("row", [0, 1, 0, 1, 0, 1]),
            "is_base": ("row", [1, 0, 1, 0, 1, 0]),
        },
        coords={"output": outputs, "group": ["p", "q", "p x q"]},
    )
    total = cv.total_errors(table, "griffith")[:, k]
    # p's runs carry q's base error, q's runs p's; the combination's reference (2, 1) is q's
    # base: its own error in q, 0.02, is added (and p = 2 is p's reference: 0)
    np.testing.assert_allclose(total, [0.12, 0.02, 0.12, 0.1, 0.07, 0.02])
