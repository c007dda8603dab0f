"""Issue 11 through the real CLI: a report for any sweep, the summary table, ``show``, results
tied to their study file, errors as messages, file modes, CF compliance and common grids."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import netCDF4
import numpy as np
import pytest

from lsmstudy.study.combine import StaleResults
from lsmstudy.study.reader import open_study
from lsmstudy.study.spec import load_study

BIN = Path(sys.executable).parent
LSM = str(BIN / "lsmstudy")

BASE = """
[study]
name = "{name}"
output = "{out}"
[sample]
length = 0.3e-3
width = 0.1e-3
particle_diameter = 10e-6
[drive]
kind = "flyer"
thickness = 0.1e-3
velocity = {velocity}
[voids]
porosity = 0.1
diameter = 30e-6
[outputs]
n_probes = {probes}
[sweep]
"""

pytestmark = pytest.mark.slow


def lsm(*args, **kw):
    return subprocess.run([LSM, *map(str, args)], capture_output=True, text=True, **kw)


def write(path: Path, sweep: str, out="results", name="s", velocity=400.0, probes=1) -> Path:
    path.write_text(
        BASE.format(name=name, out=out, velocity=velocity, probes=probes) + sweep.strip() + "\n"
    )
    return path


def no_traceback(res):
    assert "Traceback" not in res.stdout + res.stderr, res.stderr
    assert res.stderr.startswith("error: "), res.stderr


def high_priority_failures(nc: Path, version: str) -> list[str]:
    """What the IOOS compliance checker finds at high priority (the names of failed checks)."""
    report = nc.parent / f".{nc.name}.{version}.json"
    subprocess.run(
        [str(BIN / "compliance-checker"), "--test", version, "-f", "json", "-o", str(report),
         str(nc)],
        capture_output=True, text=True,
    )  # fmt: skip
    found = json.loads(report.read_text())[version]["high_priorities"]
    report.unlink()
    return [f"{c['name']}: {c['msgs']}" for c in found if c["msgs"]]


# over 60 s on a loaded machine (32 s quiet, 94 s loaded; 2026-12-25): a real 8-case study on a
# local cluster, then its report and figures; the module's first, so it pays the cluster's start and
# the workers' first loads
def test_a_zip_and_seed_study_gets_a_report_per_zip_point_with_seeds_apart(tmp_path):
    path = write(
        tmp_path / "zip.toml",
        """
seed = {count = 2}
[[sweep.zip]]
"voids.diameter" = [30e-6, 40e-6]
"grains.size" = [20e-6, 40e-6]
""",
    )
    res = subprocess.run(
        ["sh", "-c", f"umask 027 && {LSM} run {path} --workers 1"], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stdout + res.stderr
    out = tmp_path / "results"
    study = load_study(path)

    # 5. files readable as the umask allows (027: group may read, others not)
    for p in [out / "study.nc", out / "study.toml", *study.cases_dir.glob("*.nc")]:
        assert p.stat().st_mode & 0o777 == 0o640, p

    # 5. a CF checker accepts study.nc and each case file (no high-priority finding)
    case_file = study.case_file(study.cases[0].id)
    for nc in (out / "study.nc", case_file):
        assert high_priority_failures(nc, "cf:1.8") == [], nc
    with netCDF4.Dataset(out / "study.nc") as f:
        assert f.Conventions == "CF-1.8"
        assert not [n for n, v in f.variables.items() if v.dtype == np.int64]
        for name in ("time", "probe", "slab", "case"):
            assert "_FillValue" not in f.variables[name].ncattrs(), name
        assert f.variables["time"].axis == "T" and f.variables["time"].standard_name == "time"
        # 9. the paper's four parameters are coordinates whether swept or not
        for name in ("porosity", "void_diameter", "impact_velocity", "seed"):
            assert name in f.variables, name
        np.testing.assert_allclose(f.variables["porosity"][:], 0.1)

    # 1. the report: x is the zip group (not "all"), every seed kept apart, a table per point
    rep = lsm("report", path, "--format", "png,svg", "-o", tmp_path / "figs")
    assert rep.returncode == 0, rep.stderr
    figs = tmp_path / "figs"
    for name in ("free_surface_velocity", "damage_profile", "shielding", "damage_fraction"):
        for fmt in ("png", "svg"):
            assert (figs / f"{name}.{fmt}").stat().st_size > 5_000, (name, fmt)
    index = (figs / "report.md").read_text()
    assert "x = void_diameter" in index and "# Study s" in index
    for name in ("shielding", "damage_fraction", "damage_profile", "damage_map_"):
        assert f"**{name}" in index
    assert "largest final damage fraction" in index  # how the damage map's case is chosen
    svg = (figs / "shielding.svg").read_text()
    assert "seed 0" in svg and "seed 1" in svg and "mean ± s.d. over seeds" in svg
    assert "s: shielded and damaged depth" in svg  # the title names the study
    # the summary: one row per zip point, each with its two seeds, never averaged together
    lines = rep.stdout.splitlines()
    head = lines.index("summary per swept point:")
    table = lines[head + 1 : head + 4]
    assert table[0].split()[:3] == ["void", "diameter", "seeds"]
    assert [r.split()[:3] for r in table[1:]] == [["30", "um", "2/2"], ["40", "um", "2/2"]]
    assert "±" in table[1]

    # a seed is never a layout axis; an unknown name is refused
    bad = lsm("report", path, "--x", "seed")
    assert bad.returncode == 2 and "seeds are never a layout axis" in bad.stderr
    bad = lsm("report", path, "--hue", "velocity")
    assert bad.returncode == 2 and "not a swept parameter" in bad.stderr
    no_traceback(bad)

    # 2. show: one case's record, probes and damage map
    cid = next(c.id for c in study.cases if c.swept["seed"] == 1)
    theirs = tmp_path / f"damage_map_{cid}.png"  # the report's own map, beside --map's file
    theirs.write_bytes(b"the report's map")
    shown = lsm("show", path, "--case", cid[:6], "--map", tmp_path / "map.png")
    assert shown.returncode == 0, shown.stderr
    assert f"case {cid}" in shown.stdout and "probes:" in shown.stdout
    assert "damaged depth" in shown.stdout and "seed 1" in shown.stdout
    assert (tmp_path / "map.png").stat().st_size > 5_000
    assert theirs.read_bytes() == b"the report's map"  # it was drawn over, then moved away
    assert not list(tmp_path.glob(".map-*"))
    # --map a folder: the map goes into it (it wrote a PNG into the folder's parent, issue 36)
    maps = tmp_path / "maps" / "inner"
    maps.mkdir(parents=True)
    shown = lsm("show", path, "--case", cid[:6], "--map", maps)
    assert shown.returncode == 0, shown.stderr
    assert [p.name for p in maps.iterdir()] == [f"damage_map_{cid}.png"]
    assert [p.name for p in maps.parent.iterdir()] == ["inner"]

    # 4. report on a single case's file: a message, not KeyError: 'status'
    single = lsm("report", case_file)
    assert single.returncode == 2 and "not a study's study.nc" in single.stderr
    no_traceback(single)
    # 4. a report into a folder that cannot be written
    ro = "/sys/lsmstudy-report" if os.geteuid() == 0 else tmp_path / "ro" / "x"
    if os.geteuid() != 0:
        (tmp_path / "ro").mkdir(mode=0o555)
    res = lsm("report", path, "-o", ro)
    assert res.returncode == 6, res.stderr
    no_traceback(res)


def test_a_sample_length_sweep_has_common_probe_and_slab_grids(tmp_path):
    path = write(tmp_path / "len.toml", '"sample.length" = [0.2e-3, 0.3e-3]\n', probes=3)
    res = lsm("run", path, "--workers", "1")
    assert res.returncode == 0, res.stdout + res.stderr
    ds = open_study(path)
    assert ds.sizes["probe"] == 3  # not a union of 6 depths
    assert list(ds["probe"].values) == [1, 2, 3]
    np.testing.assert_allclose(ds["probe_fraction"].values, [[0.25, 0.5, 0.75]] * 2)
    lengths = ds["sample_length"].values
    np.testing.assert_allclose(
        ds["probe_depth"].values, ds["probe_fraction"].values * lengths[:, None]
    )
    assert lengths[1] > 1.4 * lengths[0]
    # slabs by number; the shorter sample has fewer, NaN beyond its rear face
    short, long_ = ds["slab_depth"].values
    assert np.isfinite(long_).sum() > np.isfinite(short).sum()
    assert np.isnan(ds["damage_profile"].values[0][~np.isfinite(short)]).all()
    assert np.isfinite(ds["damage_profile"].values[1][np.isfinite(long_)]).all()
    # the report plots each length on its own: two rows, nothing averaged across lengths
    rep = lsm("report", path)
    assert rep.returncode == 0, rep.stderr
    assert "x = sample.length" in (tmp_path / "results" / "report.md").read_text()
    lines = rep.stdout.splitlines()
    head = lines.index("summary per swept point:")
    assert [r.split()[:3] for r in lines[head + 2 : head + 4]] == [
        ["200", "um", "1/1"],
        ["300", "um", "1/1"],
    ]


# over 60 s on a loaded machine (27 s quiet, 68 s loaded; 2026-12-25): five small studies through
# the CLI (resume, stale, foreign, --replace, prune)
def test_results_are_tied_to_their_study_file(tmp_path):
    path = write(tmp_path / "pv.toml", '"drive.velocity" = [300.0, 600.0]\n')
    assert lsm("run", path, "--workers", "1").returncode == 0
    st = lsm("status", path)
    assert st.returncode == 0, st.stdout
    assert "2 done, 0 failed, 0 missing" in st.stdout
    assert "summary per swept point" in st.stdout and "impact velocity" in st.stdout

    # 3. paths follow the study file, not the current folder
    st = lsm("status", path.resolve(), cwd="/")
    assert st.returncode == 0 and "2 done" in st.stdout, st.stdout
    probe = subprocess.run(
        [sys.executable, "-c", f"import lsmstudy; print(lsmstudy.open_study({str(path)!r}).sizes)"],
        capture_output=True, text=True, cwd="/",
    )  # fmt: skip
    assert probe.returncode == 0 and "'impact_velocity': 2" in probe.stdout, probe.stderr

    # a report into a folder that cannot be written... and one that can
    # 3. an edited study file: its old study.nc is never served
    path.write_text(path.read_text().replace("600.0", "500.0"))
    rep = lsm("report", path)
    assert rep.returncode == 5 and "the study file changed" in rep.stderr, rep.stderr
    no_traceback(rep)
    with pytest.raises(StaleResults):
        open_study(path)
    st = lsm("status", path)
    assert st.returncode == 1  # a missing case
    assert "1 done, 0 failed, 1 missing" in st.stdout and "is stale" in st.stdout
    assert "1 file belongs to no case of this study" in st.stdout  # the 600 m/s case
    # the table from the finished cases' own files while study.nc is stale
    assert "summary per swept point (from the finished cases' files)" in st.stdout
    assert re.search(r"300 m/s +1/1 ", st.stdout)
    assert re.search(r"500 m/s +0/1 +\(missing\)", st.stdout)
    assert "600 m/s" not in st.stdout
    res = lsm("run", path, "--workers", "1")
    assert res.returncode == 0 and "1 file in" in res.stdout, res.stdout
    assert lsm("report", path).returncode == 0
    pruned = lsm("prune", path)
    assert pruned.returncode == 0 and pruned.stdout.count("orphan ") == 1
    assert "run with --yes" in pruned.stdout
    pruned = lsm("prune", path, "--yes")
    assert pruned.returncode == 0 and pruned.stdout.count("deleted ") == 1
    assert len(list((tmp_path / "results" / "cases").glob("*.nc"))) == 2
    assert "nothing to prune" in lsm("prune", path).stdout

    # 3. a second study file writing to the same folder is refused, not mixed in
    other = write(tmp_path / "other.toml", "seed = [7]\n")
    res = lsm("run", other)
    assert res.returncode == 5 and "holds the results of another study file" in res.stderr
    assert str(path.resolve()) in res.stderr
    st = lsm("status", path)
    assert st.returncode == 0 and "another study file" not in st.stdout
    cases = tmp_path / "results" / "cases"
    theirs = sorted(p.name for p in cases.glob("*.nc"))
    res = lsm("run", other, "--replace", "--workers", "1")
    assert res.returncode == 0, res.stderr
    st = lsm("status", path)
    assert "last run by another study file" in st.stdout
    rep = lsm("report", path)
    assert rep.returncode == 5 and "another study file" in rep.stderr
    # ... and the new owner's prune deletes nothing of the study it took over (issue 36: it
    # deleted both of the first study's case files)
    pruned = lsm("prune", other, "--yes")
    assert pruned.returncode == 0 and "deleted" not in pruned.stdout, pruned.stdout
    assert "kept: 2 cases of the study file(s) this one took over" in pruned.stdout
    assert str(path.resolve()) in pruned.stdout
    assert set(theirs) < {p.name for p in cases.glob("*.nc")}


def test_user_mistakes_are_messages_with_their_exit_codes(tmp_path):
    def study(sweep="seed = [1]\n", **edits):
        text = BASE.format(name="e", out=tmp_path / "out", velocity=400.0, probes=1) + sweep
        for old, new in edits.items():
            text = text.replace(old, new)
        p = tmp_path / "e.toml"
        p.write_text(text)
        return p

    # 4. material input the lattice cannot represent
    res = lsm("plan", study(**{"[sample]": '[material]\npreset = "aluminia"\n[sample]'}))
    assert res.returncode == 2 and "material.preset: unknown material preset 'aluminia'" in (
        res.stderr
    )
    no_traceback(res)
    res = lsm("plan", study(**{"[sample]": "[material]\npoisson_ratio = 0.3\n[sample]"}))
    assert res.returncode == 2 and "material.poisson_ratio" in res.stderr
    assert "nu <= 1/4 (plane strain" in res.stderr and "(in the case" not in res.stderr
    no_traceback(res)
    # a folder given as the study file
    res = lsm("status", tmp_path)
    assert res.returncode == 2 and "is a folder" in res.stderr
    no_traceback(res)
    # a top-level key after a section: the hint says why it was read as that section's
    res = lsm("plan", study(**{"n_probes = 1": "n_probes = 1\nseed = 3"}))
    assert res.returncode == 2 and "outputs.seed: unknown key" in res.stderr
    assert "must come before the first [section]" in res.stderr
    # 9. negative workers
    res = lsm("run", study(), "--workers", "-1")
    assert res.returncode == 2 and "--workers" in res.stderr and "greater than" in res.stderr
    # 9. plural and the cost of tiny cases; no empty "(in the case )"
    plan = lsm("plan", study())
    assert plan.returncode == 0 and "1 case, 1 to run" in plan.stdout
    assert "about 0 core-seconds" not in plan.stdout and "about 0 s" not in plan.stdout
    res = lsm("plan", study(sweep="", **{"[sweep]": "", "porosity = 0.1": "porosity = 0.45"}))
    assert res.returncode == 2 and "(in the case )" not in res.stderr
    # 4. status exits non-zero while cases are missing
    st = lsm("status", study())
    assert st.returncode == 1 and "1 missing" in st.stdout
    # 4. an output folder that cannot be written: a message, exit 6
    ro = "/sys/lsmstudy-test" if os.geteuid() == 0 else tmp_path / "ro"
    if os.geteuid() != 0:
        ro.mkdir(mode=0o555)
    res = lsm("run", study(**{str(tmp_path / "out"): str(ro)}))
    assert res.returncode == 6 and "cannot write the results" in res.stderr, res.stderr
    no_traceback(res)
    # 4. an unreachable scheduler: a message, exit 6 (a port that refuses: said at once)
    res = lsm("run", study(), "--scheduler", "tcp://127.0.0.1:9", "--timeout", "1")
    assert res.returncode == 6 and "the connection was refused" in res.stderr, res.stderr
    no_traceback(res)
    # report of a study that has not run
    res = lsm("report", study())
    assert res.returncode == 5 and "run the study first" in res.stderr


def test_version_short_help_and_examples_in_every_help():
    v = lsm("--version")
    assert v.returncode == 0 and v.stdout.startswith("lsmstudy 0.")
    top = lsm("-h")
    assert top.returncode == 0 and "Exit codes" in top.stdout and "Examples" in top.stdout
    for command in ("case", "plan", "run", "status", "report", "show", "prune"):
        out = lsm(command, "-h")
        assert out.returncode == 0 and "Usage" in out.stdout, command
        assert "Example" in out.stdout and f"lsmstudy {command} " in out.stdout, command


def test_the_seed_key_keeps_the_colours_legend_on_the_same_axes():
    # a one-panel figure draws the colours' legend and the seeds' key on the same axes;
    # ax.legend replaces a legend, so the colours' one was lost (the demo's plots had no
    # porosity legend)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.legend import Legend

    from lsmstudy.analysis import report

    fig, ax = plt.subplots()
    for p in (0.0, 0.2):
        ax.plot([0, 1], [p, p], label=f"porosity {p:g}")
    ax.legend(title="porosity")
    report._seed_legend(ax, [0, 1], "marker")
    fig.canvas.draw()
    legends = [c for c in ax.get_children() if isinstance(c, Legend)]
    titles = sorted(leg.get_title().get_text() for leg in legends)
    assert titles == ["key", "porosity"]
    texts = [t.get_text() for leg in legends for t in leg.get_texts()]
    assert {"porosity 0", "porosity 0.2", "seed 0", "seed 1"} <= set(texts)
    plt.close(fig)
