"""One front door (issue 36): every command reads a file's [study] section through
``study.header`` and refuses a bad one the same way, writing nothing. Through the real command
line (Typer's runner, in this process: each refusal comes before any case is built), with one
check through the installed script."""

import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lsmstudy.cli import app

SCENE = """
[sample]
length = 0.2e-3
width = 40e-6
particle_diameter = 10e-6
[drive]
kind = "flyer"
thickness = 50e-6
velocity = 300.0
[outputs]
n_probes = 1
"""

KINDS = {
    "study": SCENE + "[sweep]\nseed = [0, 1]\n",
    "converge": SCENE + "[converge]\ntime_step_factor = [0.05, 0.1]\n",
    "explore": SCENE
    + """[voids]
diameter = 20e-6
[explore]
parameters = { "voids.porosity" = [0.0, 0.2] }
points = { "voids.porosity" = 3 }
quantity = "damaged_depth"
goal = "contour"
level = 0.5
seeds = { min = 1, max = 2, start = 0 }
budget = 4
""",
    "calibrate": (Path(__file__).parents[1] / "studies/materials/alumina.toml")
    .read_text()
    .split("[material]", 1)[1]
    .join(["[material]", ""]),
}
# every command and the kind of file it takes
COMMANDS = {
    "run": "study",
    "plan": "study",
    "status": "study",
    "report": "study",
    "show": "study",
    "prune": "study",
    "converge": "converge",
    "calibrate": "calibrate",
    "explore": "explore",
}
BAD_NAMES = {
    "dot-dot": '".."',
    "parent": '"../x"',
    "absolute": '"/abs/path"',
    "control": '"a\\nb"',
    "long": '"' + "n" * 300 + '"',
    "integer": "123",
    "empty": '""',
}

runner = CliRunner()


def invoke(*args):
    res = runner.invoke(app, [str(a) for a in args])
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    return res


def write(folder: Path, kind: str, study: str, file: str = "s.toml") -> Path:
    path = folder / file
    path.write_text(f"[study]\n{study}\n" + KINDS[kind])
    return path


def tree(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("bad", BAD_NAMES)
def test_every_command_refuses_a_bad_name_and_writes_nothing(tmp_path, command, bad):
    """A name that is not one plain folder name: exit 2, the key named, nothing written
    anywhere under the test's folder (the study file's folder, its parent and beyond)."""
    inner = tmp_path / "a" / "b"
    inner.mkdir(parents=True)
    path = write(inner, COMMANDS[command], f"name = {BAD_NAMES[bad]}")
    before, outside = tree(tmp_path), Path("/abs/path").exists()
    res = invoke(command, path)
    assert res.exit_code == 2, (res.exit_code, res.output)
    assert "study.name" in res.output and "Traceback" not in res.output, res.output
    assert tree(tmp_path) == before
    assert Path("/abs/path").exists() == outside  # (ecd79b1's converge wrote a study there)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_refuses_the_study_files_own_folder_as_its_results(tmp_path, command):
    """output = "." (and ".."): the tool's study.toml, report.md and cases/ would land among
    the user's files, and prune would delete there. The user's files are left as they were."""
    own = tmp_path / "work"
    own.mkdir()
    (own / "report.md").write_text("my notes\n")
    for output in (".", ".."):
        path = write(own, COMMANDS[command], f'name = "x"\noutput = "{output}"', "study.toml")
        text = path.read_text()
        res = invoke(command, path)
        assert res.exit_code == 2, (output, res.output)
        assert "study.output" in res.output and "own folder" in res.output, res.output
        assert path.read_text() == text and (own / "report.md").read_text() == "my notes\n"
        assert tree(tmp_path) == ["work", "work/report.md", "work/study.toml"]


def test_a_folder_of_the_users_own_files_is_refused_an_empty_or_own_one_taken(tmp_path):
    path = write(tmp_path, "study", 'name = "x"\noutput = "mine"')
    (tmp_path / "mine").mkdir()
    assert invoke("plan", path).exit_code == 0  # empty: fine
    (tmp_path / "mine" / "data.csv").write_text("1,2\n")
    res = invoke("plan", path)
    assert res.exit_code == 2 and "lsmstudy did not make (data.csv)" in res.output, res.output
    (tmp_path / "mine" / ".study.json").write_text("{}")  # one of lsmstudy's
    assert invoke("plan", path).exit_code == 0


def test_the_copy_a_run_keeps_is_refused(tmp_path):
    """``run`` on ``<output>/study.toml`` recomputed every case into results/x/results/x."""
    out = tmp_path / "results" / "x"
    out.mkdir(parents=True)
    (out / ".study.json").write_text('{"study_file": "../../s.toml"}')
    copy = out / "study.toml"
    copy.write_text("[study]\nname = 'x'\n" + KINDS["study"])
    for command in ("run", "plan", "status"):
        res = invoke(command, copy)
        assert res.exit_code == 2 and "the copy of a study file" in res.output, res.output
    assert tree(out) == [".study.json", "study.toml"]


@pytest.mark.parametrize("command", COMMANDS)
def test_missing_folder_garbage_and_empty_files_are_messages(tmp_path, command):
    """converge and calibrate raised an uncaught StudyError on these; an empty study file was
    planned as one all-defaults case without a word."""
    (tmp_path / "garbage.toml").write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe")
    (tmp_path / "empty.toml").write_text("")
    (tmp_path / "folder.toml").mkdir()
    for name, words in (
        ("missing.toml", "no such file"),
        ("folder.toml", "is a folder"),
        ("garbage.toml", "not a text"),
        ("empty.toml", "is empty"),
    ):
        res = invoke(command, tmp_path / name)
        assert res.exit_code == 2, (name, res.exit_code, res.output)
        assert words in res.output and "Traceback" not in res.output, res.output


@pytest.mark.parametrize(
    "levels, words",
    [
        ("particles_per_void = [0.0, 5]", "expected numbers > 0"),
        ("time_step_factor = [0.0, 0.1]", "expected numbers > 0"),
        ('time_step_factor = ["fast"]', 'or "limit"'),
        ("damping_ratio = [-0.1]", "expected numbers >= 0"),
    ],
)
def test_converge_levels_that_cannot_run_are_refused(tmp_path, levels, words):
    """particles_per_void = 0 raised a ZeroDivisionError."""
    path = tmp_path / "c.toml"
    path.write_text(SCENE + "[voids]\ndiameter = 20e-6\n[converge]\n" + levels + "\n")
    res = invoke("converge", path, "--plan")
    assert res.exit_code == 2 and words in res.output, res.output


def test_the_installed_script_refuses_the_same_way(tmp_path):
    path = write(tmp_path, "calibrate", 'name = "../../../elsewhere/x"')
    script = Path(sys.executable).parent / "lsmstudy"
    res = subprocess.run([str(script), "calibrate", str(path)], capture_output=True, text=True)
    assert res.returncode == 2 and "study.name" in res.stderr, res.stderr
    assert "Traceback" not in res.stderr
    assert tree(tmp_path) == ["s.toml"]


@pytest.mark.parametrize(
    "drive, ok",
    [
        ('kind = "flyer"\nthickness = 50e-6\nvelocity = 1e5', False),  # 9 c_L: ran "ok" before
        ('kind = "flyer"\nthickness = 50e-6\nvelocity = 11000.0', False),  # strain 0.53
        ('kind = "flyer"\nthickness = 50e-6\nvelocity = 10000.0', True),  # strain 0.48
        ('kind = "piston"\nvelocity = 5400.0', False),  # a piston: u_p = v, strain 0.52
        ('kind = "piston"\nvelocity = 5000.0', True),
    ],
)
def test_an_impact_the_lattice_cannot_carry_is_refused_before_it_runs(tmp_path, drive, ok):
    """The impact's elastic strain u_p / c_L (c_L 10,407 m/s, the default alumina's lattice) at 0.5
    or more: refused by plan (and so by run), naming the key and the largest velocity."""
    path = tmp_path / "s.toml"
    path.write_text(SCENE.replace(SCENE[SCENE.index("[drive]") : SCENE.index("[outputs]")],
                                  f"[drive]\n{drive}\n"))  # fmt: skip
    res = invoke("plan", path)
    if ok:
        assert res.exit_code == 0, res.output
    else:
        assert res.exit_code == 2 and "drive.velocity" in res.output, res.output
        assert "impact strain" in res.output and "keep drive.velocity below" in res.output


def test_the_impact_strain_of_a_flyer_of_another_material_is_the_impedance_match():
    """u_p = v Z_f / (Z_f + Z_t): a copper flyer (its impedance a little above the alumina
    lattice's) drives a little more than half its velocity into it; alumina on itself half."""
    from lsmstudy.model.case import resolve_case
    from lsmstudy.model.clock import impact_strain
    from lsmstudy.model.flyer import build_flyer
    from lsmstudy.model.scene import geometry

    def strain(material):
        case = {
            "sample": {"length": 0.2e-3, "width": 40e-6, "particle_diameter": 10e-6},
            "drive": {"kind": "flyer", "thickness": 50e-6, "velocity": 1000.0},
        }
        if material:
            case["drive"]["material"] = material
        rc = resolve_case(case)
        mat, spr, n_rows, n_cols, n_flyer = geometry(rc)
        flyer = build_flyer(rc, mat, n_flyer, n_cols)
        return impact_strain(rc, spr, None if flyer is None else flyer.springs), spr, flyer

    same, spr, _ = strain(None)
    assert same == pytest.approx(500.0 / spr.c_l, rel=1e-12)
    copper, spr, flyer = strain("copper")
    z_f, z_t = flyer.springs.mass * flyer.springs.c_l, spr.mass * spr.c_l
    assert z_f > z_t and copper == pytest.approx(1000.0 * z_f / (z_f + z_t) / spr.c_l)
    assert same < copper < 1.1 * same


def test_a_study_nc_copied_in_from_elsewhere_is_named_as_recorded(tmp_path):
    """A foreign study.nc was reported under a path that does not exist (its relative record
    resolved against this folder); now as recorded, and said to be not here."""
    import netCDF4

    from lsmstudy.study.combine import StaleResults, check_current
    from lsmstudy.study.spec import load_study

    path = write(tmp_path, "study", 'name = "x"')
    study = load_study(path)
    study.output.mkdir(parents=True)
    nc = study.output / "study.nc"
    with netCDF4.Dataset(nc, "w") as f:
        f.study_digest = "0" * 16
        f.study_path = "../../../elsewhere/theirs.toml"
    with pytest.raises(StaleResults) as err:
        check_current(study, nc)
    message = str(err.value)
    assert "recorded as ../../../elsewhere/theirs.toml, which is not here" in message
    assert str(tmp_path.parent / "elsewhere") not in message


@pytest.mark.parametrize(
    "output, words",
    [('"' + "o" * 300 + '"', "a file system takes 255"), ('"~nosuchuser-lsm/x"', "study.output")],
)
@pytest.mark.parametrize("command", ["plan", "status", "report"])
def test_an_output_no_folder_can_have_is_refused(tmp_path, command, output, words):
    """A 300-byte output folder raised 'File name too long' in status and report; an unknown
    ~user, a RuntimeError in every command (review of issue 36)."""
    path = write(tmp_path, "study", f'name = "x"\noutput = {output}')
    res = invoke(command, path)
    assert res.exit_code == 2 and words in res.output, res.output
    assert tree(tmp_path) == ["s.toml"]


def test_limit_in_a_grid_with_the_damping_is_refused(tmp_path):
    """The base's limit moves with the damping: in a damping_ratio x time_step_factor grid a
    "limit" level would stand above the limit of the more damped cases."""
    path = tmp_path / "c.toml"
    path.write_text(
        SCENE + "[converge]\n[[converge.combine]]\ndamping_ratio = [0.0, 0.2]\n"
        'time_step_factor = [0.1, "limit"]\n'
    )
    res = invoke("converge", path, "--plan")
    assert res.exit_code == 2 and "moves with the damping" in res.output, res.output


def test_a_bad_case_file_leaves_no_results_folder(tmp_path):
    """case checked its output (and made its folder) before the case's keys."""
    path = tmp_path / "c.toml"
    path.write_text(SCENE.replace("velocity = 300.0", "velocty = 300.0"))
    res = invoke("case", path)
    assert res.exit_code == 2 and "velocty" in res.output
    assert tree(tmp_path) == ["c.toml"]


def test_an_explore_grid_is_bounded_and_a_large_one_estimated_from_a_sample(tmp_path):
    big = KINDS["explore"].replace(
        'parameters = { "voids.porosity" = [0.0, 0.2] }\npoints = { "voids.porosity" = 3 }',
        'parameters = { "voids.porosity" = [0.0, 0.2], "drive.velocity" = [100.0, 900.0] }\n'
        'points = { "voids.porosity" = {n}, "drive.velocity" = {n} }',
    )
    path = tmp_path / "e.toml"
    path.write_text(big.replace("{n}", "400"))  # 160,000 points
    res = invoke("explore", path, "--plan")
    assert res.exit_code == 2 and "more than 100,000" in res.output, res.output
    path.write_text(big.replace("{n}", "40").replace("budget = 4", "budget = 10000"))
    res = invoke("explore", path, "--plan")
    assert res.exit_code == 0 and "1600 grid points; at most 3200 cases" in res.output, res.output


def test_calibrates_most_cases_count_every_round_it_can_run(tmp_path):
    """The ladder's max_rounds - 1 more rounds and its final one, the spall fit's 2 R - 1
    rounds of two tests: 14 + 4 x 7 + 2 x 7 = 56 cases for the shipped file (it said 47)."""
    from lsmstudy.analysis.calibrate import estimate, load

    plan = load(Path(__file__).parents[1] / "studies/materials/alumina.toml")
    est = estimate(plan)
    rounds, ladder = plan.options["max_rounds"], plan.options["ladder"]
    assert est["cases"] == 2 + ladder + 5
    assert est["most_cases"] == est["cases"] + rounds * ladder + 2 * (2 * rounds - 1)


def test_the_kept_record_follows_takeovers_both_ways_and_an_unreadable_one_is_foreign(tmp_path):
    """B takes A's folder over, then A takes it back: each keeps the other's case files only,
    never its own, and only files still there; a .study.json that cannot be read is not
    taken as nobody's (run without --replace would have reused the folder)."""
    import json

    from lsmstudy.study.provenance import kept_ids, orphans, ownership, record_owner
    from lsmstudy.study.spec import load_study

    (tmp_path / "a.toml").write_text('[study]\nname = "a"\noutput = "shared"\n' + KINDS["study"])
    (tmp_path / "b.toml").write_text(
        '[study]\nname = "b"\noutput = "shared"\n' + KINDS["study"].replace("[0, 1]", "[5]")
    )
    a, b = load_study(tmp_path / "a.toml"), load_study(tmp_path / "b.toml")
    a.cases_dir.mkdir(parents=True)
    for c in a.cases:
        a.case_file(c.id).write_text("")
    record_owner(a)
    assert ownership(b)[0] == "foreign"
    record_owner(b)
    assert set(kept_ids(b)) == {c.id for c in a.cases} and orphans(b) == []
    b.case_file(b.cases[0].id).write_text("")
    a.case_file(a.cases[1].id).unlink()  # gone: no longer kept
    record_owner(a)  # A takes it back
    rec = json.loads((a.output / ".study.json").read_text())
    assert [k["cases"] for k in rec["kept"]] == [[b.cases[0].id]], rec
    assert set(kept_ids(a)) == {b.cases[0].id}
    (a.output / ".study.json").write_text("{not json")
    assert ownership(a)[0] == "foreign"
