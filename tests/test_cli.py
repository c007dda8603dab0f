"""The real command-line entry point."""

import subprocess
import sys
import time
from pathlib import Path

from lsmstudy.run.dataset import open_dataset

BIN = Path(sys.executable).parent / "lsmstudy"

TINY = """
[sample]
length = 0.2e-3
width = 40e-6
particle_diameter = 10e-6
[drive]
kind = "flyer"
thickness = 50e-6
velocity = 20.0
[fracture]
criterion = "none"
[outputs]
n_probes = 2
"""


def run(*args, **kw):
    return subprocess.run([str(BIN), *args], capture_output=True, text=True, **kw)


def test_help_is_fast_and_imports_nothing_heavy():
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        out = run("--help")
        times.append(time.perf_counter() - t0)
        assert out.returncode == 0 and "case" in out.stdout
    assert min(times) < 1.0
    for command in ("case", "plan", "run", "status", "report"):
        t = []
        for _ in range(2):
            t0 = time.perf_counter()
            out = run(command, "--help")
            t.append(time.perf_counter() - t0)
            assert out.returncode == 0 and "Usage" in out.stdout, command
        assert min(t) < 1.0, command
    probe = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, lsmstudy.cli; print(sorted(m for m in ('numba', 'dask', 'xarray', "
            "'matplotlib') if m in sys.modules))",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert probe.stdout.strip() == "[]"


def test_python_dash_m_runs_the_command_line_as_the_script_does():
    script = run("plan", "--help")
    assert script.returncode == 0 and "Usage" in script.stdout
    for module in ("lsmstudy", "lsmstudy.cli"):
        out = subprocess.run(
            [sys.executable, "-m", module, "plan", "--help"], capture_output=True, text=True
        )
        assert out.returncode == 0, (module, out.stderr[-2000:])
        assert "Usage" in out.stdout and "plan" in out.stdout, module  # it did nothing before


def test_case_command_writes_a_dataset(tmp_path):
    case = tmp_path / "tiny.toml"
    case.write_text(TINY)
    out_file = tmp_path / "out" / "tiny.nc"
    out = run("case", str(case), "-o", str(out_file))
    assert out.returncode == 0, out.stderr
    assert f"wrote {out_file}" in out.stdout
    with open_dataset(out_file) as ds:
        assert ds.free_surface_velocity.attrs["units"] == "m s-1"
        assert ds.attrs["case.drive.velocity"] == 20.0
        assert float(ds.free_surface_velocity.max()) > 15.0
    assert not list(out_file.parent.glob("*.part"))  # nothing half-written left behind
    assert not list(out_file.parent.glob(".*.probe"))  # the writability check's file is gone
    # the bar ends at 100 % (it stopped at 0.2 to 2.3 %: its fraction is of the latest end,
    # and a run settles sooner; issue 36)
    assert out.stderr.rstrip().endswith("100.0 %"), out.stderr[-300:]


def test_case_command_refuses_an_unwritable_output_before_it_runs(tmp_path):
    """-o into a path that cannot be written failed only after the whole simulation."""
    case = tmp_path / "tiny.toml"
    case.write_text(TINY)
    (tmp_path / "a-file").write_text("")
    for target in (tmp_path / "a-file" / "x.nc", tmp_path):  # under a file; a folder
        out = run("case", str(case), "-o", str(target))
        assert out.returncode == 6 and f"cannot write {target}" in out.stderr, out.stderr
        assert "particles" not in out.stdout and "Traceback" not in out.stderr
    for flag, value in (("--threads", "1000"),):
        out = run("case", str(case), flag, value)
        assert out.returncode == 2 and "this machine has" in out.stderr, out.stderr
    out = run("run", str(case), "--scheduler", "")
    assert out.returncode == 2 and "--scheduler ''" in out.stderr, out.stderr


def test_bad_key_is_a_clear_error_and_writes_nothing(tmp_path):
    case = tmp_path / "bad.toml"
    case.write_text(TINY.replace("velocity = 20.0", "velocty = 20.0"))
    out_file = tmp_path / "bad.nc"
    out = run("case", str(case), "-o", str(out_file))
    assert out.returncode == 2
    assert "drive.velocty: unknown key (did you mean 'velocity'?)" in out.stderr
    assert str(case) in out.stderr
    assert not out_file.exists()


def test_case_command_writes_beside_the_case_file_by_default(tmp_path):
    case = tmp_path / "tiny.toml"
    case.write_text(TINY)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = run("case", str(case), cwd=elsewhere)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "results" / "tiny.nc").exists()
    assert not (elsewhere / "results").exists()


def test_a_flyer_of_another_material_is_said_and_recorded(tmp_path):
    case = tmp_path / "steel.toml"
    case.write_text(TINY.replace('kind = "flyer"', 'kind = "flyer"\nmaterial = "steel"'))
    out = run("case", str(case), "-o", str(tmp_path / "steel.nc"))
    assert out.returncode == 0, out.stderr
    assert "note: flyer steel: density 7900 kg/m3 and c_L 5658 m/s exact" in out.stderr
    assert "shear stiffness is given up" in out.stderr
    ds = open_dataset(tmp_path / "steel.nc")
    assert ds.attrs["used.drive.material"] == "steel"
    assert ds.attrs["used.drive.shear_stiffness_given_up"] == "true"
    # a study says it once per flyer, in plan (and run)
    study = tmp_path / "flyers.toml"
    study.write_text(
        '[study]\nname = "flyers"\n' + TINY + '[sweep]\n"drive.material" = ["steel", "target"]\n'
    )
    out = run("plan", str(study))
    assert out.returncode == 0, out.stderr
    assert out.stderr.count("note: flyer") == 1 and "steel" in out.stdout
    # a metal target and a piston with a material are refused with the key
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY + '[material]\npreset = "copper"\n')
    out = run("case", str(bad))
    assert out.returncode == 2 and "material.preset: 'copper' is a metal" in out.stderr
    bad.write_text(TINY.replace('kind = "flyer"', 'kind = "piston"\nmaterial = "steel"'))
    out = run("case", str(bad))
    assert out.returncode == 2 and "drive.material: a piston has no material" in out.stderr
