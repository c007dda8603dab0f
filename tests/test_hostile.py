"""The platform under careless and hostile use (issue 23), through the real CLI: nothing of
another study deleted, no wrong or damaged case file served, every mistake a message with an
exit code, sizes refused before anything is allocated, names kept in their folder, files that
xarray opens with no options."""

import json
import os
import resource
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from lsmstudy.run.dataset import open_dataset
from lsmstudy.study.spec import load_study

BIN = Path(sys.executable).parent
LSM = str(BIN / "lsmstudy")

BASE = """
[study]
name = "{name}"
output = "{out}"
[sample]
length = 0.2e-3
width = 0.1e-3
particle_diameter = 10e-6
[drive]
kind = "flyer"
thickness = 0.1e-3
velocity = 300.0
[outputs]
n_probes = 1
"""


SCENE = "[sample]" + BASE.split("[sample]", 1)[1]


def lsm(*args, env=None, **kw):
    full = {**os.environ, **(env or {})}
    return subprocess.run([LSM, *map(str, args)], capture_output=True, text=True, env=full, **kw)


def cpu_seconds() -> float:
    """CPU seconds used so far by this process's finished children."""
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def refused(res, code, *words):
    """A message (``error: ...``) with its exit code, never a traceback."""
    text = res.stdout + res.stderr
    assert "Traceback" not in text, text
    assert res.returncode == code, (res.returncode, text)
    assert "error: " in res.stderr, text
    for w in words:
        assert w in res.stderr, (w, res.stderr)


def study_file(tmp, body, name="s", out="results/s", file=None):
    path = tmp / (file or f"{name}.toml")
    path.write_text(BASE.format(name=name, out=out) + body)
    return path


# -- one small study, run once: four cases, a categorical key and an "auto" beside numbers --
SWEEP = """[sweep]
"material.preset" = ["alumina", "silicon_carbide"]
"fracture.reference_diameter" = ["auto", 10e-6]
"""


@pytest.fixture(scope="module")
def owned(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("owned")
    path = study_file(tmp, SWEEP, name="len", out="results/len")
    res = lsm("run", path, "--workers", "8")
    assert res.returncode == 0, res.stdout + res.stderr
    return tmp, path, res


@pytest.mark.slow
def test_a_sweep_of_presets_and_auto_runs_reports_and_records_how_cases_ended(owned):
    tmp, path, res = owned
    # --workers 8 for 4 cases on this machine: capped at the cases
    assert "local cluster: 4 workers" in res.stdout or "local cluster: 2 workers" in res.stdout
    assert "--workers 8: 4 cases to run, so 4 workers" in res.stdout
    study = load_study(path)
    nc = study.output / "study.nc"
    with open_dataset(nc) as ds:
        reasons = set(ds["end_reason"].values.astype(str))
        assert reasons <= {"settled", "max_end_time"} and "not recorded" not in reasons
        assert sorted(set(ds["material.preset"].values.astype(str))) == [
            "alumina",
            "silicon_carbide",
        ]
        assert set(ds["fracture.reference_diameter"].values.astype(str)) == {"auto", "1e-05"}
    rep = lsm("report", path)
    assert rep.returncode == 0, rep.stderr
    assert "Traceback" not in rep.stderr and "Mean of empty slice" not in rep.stderr
    assert "compare plateaus, not peaks" in rep.stdout  # why the peak column exceeds v
    assert "a crack severs the sample across it" in (study.output / "report.md").read_text()
    refused(lsm("report", path, "--format", ""), 2, "--format")
    # show prints every swept parameter, so no two cases read alike
    c = study.cases[-1]
    shown = lsm("show", path, "--case", c.id)
    assert shown.returncode == 0, shown.stderr
    assert "material.preset = silicon_carbide" in shown.stdout
    assert "fracture.reference_diameter = 1e-05" in shown.stdout


@pytest.mark.slow
def test_xarray_opens_every_file_with_no_options_time_in_seconds(owned):
    tmp, path, _ = owned
    study = load_study(path)
    files = [study.output / "study.nc", *sorted(study.cases_dir.glob("*.nc"))]
    for f in files:
        with xr.open_dataset(f) as ds, open_dataset(f) as ours:
            assert ds["time"].dtype == np.float64, f
            # a CF time axis (the checker's tests are in test_report.py) that xarray reads as s
            assert ds["time"].attrs["standard_name"] == "time"
            assert ds["time"].attrs["units"] == "s SINCE 2000-01-01 00:00:00"
            np.testing.assert_array_equal(ds["time"].values, ours["time"].values)
            assert float(ds["time"][0]) == 0.0
    # nothing records this machine's folders where a relative path does
    rec = json.loads((study.output / ".study.json").read_text())
    assert rec["study_file"] == os.path.join("..", "..", "len.toml")
    with xr.open_dataset(study.output / "study.nc") as ds:
        assert ds.attrs["study_path"] == os.path.join("..", "..", "len.toml")
        assert str(tmp) not in ds.attrs["history"]
    # open_mfdataset over the case files, along a new case dimension
    with xr.open_mfdataset(
        sorted(study.cases_dir.glob("*.nc")), combine="nested", concat_dim="case", join="outer"
    ) as mf:
        assert mf.sizes["case"] == 4 and mf["time"].dtype == np.float64


@pytest.mark.slow
def test_prune_and_status_leave_another_studys_results_alone(owned):
    tmp, path, _ = owned
    study = load_study(path)
    before = sorted(p.name for p in study.output.rglob("*"))
    other = study_file(tmp, "[sweep]\nseed = [7]\n", name="other", out="results/len")
    pruned = lsm("prune", other, "--yes")
    refused(pruned, 5, "another study file", "len.toml")
    assert sorted(p.name for p in study.output.rglob("*")) == before
    st = lsm("status", other)
    assert "prune' deletes" not in st.stdout and "another study file's results" in st.stdout
    assert lsm("status", path).returncode == 0  # the owner's results are all there


@pytest.mark.slow
def test_wrong_truncated_and_non_file_case_entries_are_never_served(owned, tmp_path):
    _, path, _ = owned
    copy = tmp_path / "copy"
    shutil.copytree(path.parent, copy)
    path = copy / path.name
    study = load_study(path)
    a, b, c, d = (study.case_file(x.id) for x in study.cases)
    shutil.copy(a, b)  # another case's file under b's name
    with open(c, "r+b") as fh:  # truncated to half
        fh.truncate(c.stat().st_size // 2)
    d.unlink()
    d.mkdir()  # a folder named <id>.nc
    (study.output / "study.nc").unlink()

    st = lsm("status", path)
    assert st.returncode == 1, st.stdout
    assert "1 done, 0 failed, 0 missing, 3 corrupt" in st.stdout
    assert f"corrupt {study.cases[1].id}" in st.stdout and "holds case" in st.stdout
    assert "truncated or damaged" in st.stdout and "is not a file" in st.stdout
    shown = lsm("show", path, "--case", study.cases[1].id)
    refused(shown, 1, "holds case")
    plain = lsm("show", b)  # the file itself, by its path: flagged
    assert f"WARNING: the file is named {study.cases[1].id}" in plain.stdout

    res = lsm("run", path, "--workers", "1")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "3 cases done, 0 failed, 1 already done" in res.stdout
    assert res.stdout.count("moved to") == 3
    for x in study.cases:
        with open_dataset(study.case_file(x.id)) as ds:
            assert ds.attrs["case_id"] == x.id
    # the three set-aside entries are listed, the folder too, and prune deletes them (issue 36:
    # it did not see a folder or a link set aside as .corrupt); the cases' own files stay
    assert d.with_name(d.name + ".corrupt").is_dir()
    assert "3 files belong to no case" in lsm("status", path).stdout
    pr = lsm("prune", path, "--yes")
    assert pr.returncode == 0 and pr.stdout.count("deleted") == 3, pr.stdout
    assert not d.with_name(d.name + ".corrupt").exists()
    assert sorted(p.name for p in study.cases_dir.iterdir()) == sorted(
        f"{x.id}.nc" for x in study.cases
    )


@pytest.mark.slow
def test_a_study_whose_every_case_fails_still_writes_study_nc(tmp_path):
    path = study_file(tmp_path, "[numerics]\nenergy_tolerance = 1e-12\n[sweep]\nseed = [1]\n")
    res = lsm("run", path)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "local cluster: 1 worker" in res.stdout
    study = load_study(path)
    with open_dataset(study.output / "study.nc") as ds:
        assert list(ds["status"].values.astype(str)) == ["failed"]
        assert ds["message"].values[0]
    rep = lsm("report", path)
    refused(rep, 2, "no finished case", "1 of 1 failed")


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_schedulers_that_are_not_dask_are_exit_6_within_the_timeout(tmp_path):
    path = study_file(tmp_path, "[sweep]\nseed = [1]\n")
    port = _free_port()
    http = subprocess.Popen(
        [sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=tmp_path,
    )
    try:
        time.sleep(1.0)
        for address in (f"tcp://127.0.0.1:{port}", "tls://127.0.0.1:1", "notaurl"):
            t0 = time.perf_counter()
            res = lsm("run", path, "--scheduler", address, "--timeout", "3", timeout=60)
            refused(res, 6, "--scheduler")
            assert "Exception ignored" not in res.stderr
            assert time.perf_counter() - t0 < 20, address
    finally:
        http.terminate()
        http.wait()
    # a port that refuses: said at once, not after the whole --timeout (issue 36)
    t0 = time.perf_counter()
    res = lsm("run", path, "--scheduler", f"tcp://127.0.0.1:{_free_port()}", "--timeout", "30")
    refused(res, 6, "the connection was refused")
    assert time.perf_counter() - t0 < 15


# -- refusals at plan: fast ----------------------------------------------------------------
@pytest.mark.parametrize(
    "meta,words",
    [
        ('name = ".."', "outside results/"),
        ('name = "."', "outside results/"),
        ('name = "a/b"', "path separator"),
        ('name = "a\\\\b"', "path separator"),
        ('name = "a\\nb"', "control character"),
        ('name = "a\\u0000b"', "control character"),
        ('name = "   "', "non-blank"),
        ('output = "x\\u0000y"', "control character"),
    ],
)
def test_names_that_would_escape_their_folder_are_refused(tmp_path, meta, words):
    path = tmp_path / "n.toml"
    path.write_text(f"[study]\n{meta}\n" + SCENE)
    res = lsm("plan", path)
    refused(res, 2, words)
    assert not (tmp_path / "results").exists()


def test_a_file_with_a_byte_order_mark_plans(tmp_path):
    path = study_file(tmp_path, "")
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    res = lsm("plan", path)
    assert res.returncode == 0, res.stderr


def test_numba_num_threads_zero_is_a_message(tmp_path):
    path = study_file(tmp_path, "")
    refused(lsm("plan", path, env={"NUMBA_NUM_THREADS": "0"}), 2, "NUMBA_NUM_THREADS")


@pytest.mark.parametrize(
    "body,words",
    [
        ("seed = {count = 10000000}", "10,000,000 values"),
        ("seed = [2147483648]", "netCDF int"),
        ('"outputs.snapshots" = [0, [5e-8]]', "a list of times"),
        ('"outputs.bin_rows" = [1e300]', "netCDF int"),
        ('"voids.spread" = [1e300]', "outside the range"),
        ('"drive.youngs_modulus" = [1e300]', "outside the range"),
        ('"numerics.end_time" = [1e300]', "outside the range"),
        ('"numerics.end_time" = [2147483648]', "time steps"),
        ('"numerics.max_end_time" = [1e90]', "time steps"),
        ('"outputs.snapshots" = [2147483647]', "GiB"),
        ('"sample.length" = [1.0]\n"sample.width" = [1.0]', "GiB"),
    ],
)
def test_values_that_cannot_run_are_refused_by_plan_within_seconds(tmp_path, body, words):
    path = study_file(tmp_path, "[sweep]\n" + body + "\n")
    before = cpu_seconds()
    res = lsm("plan", path, timeout=120)
    refused(res, 2, words)
    assert cpu_seconds() - before < 10  # CPU time: the machine may be loaded by others


def test_the_limits_are_raised_by_their_flags(tmp_path):
    # a dense 1 m x 1 m sample at its full width (the strip off): beyond the core-hour limit
    big = '[sweep]\n"sample.length" = [1.0]\n"sample.width" = [1.0]\n'
    path = study_file(tmp_path, big + '"numerics.strip" = ["off"]\n')
    refused(lsm("plan", path, "--max-memory", "1e6"), 2, "core-hours", "--max-core-hours")
    res = lsm("plan", path, "--max-memory", "1e6", "--max-core-hours", "1e9")
    assert res.returncode == 0, res.stderr
    # on its periodic strip (nothing random across the width) the same case is within it
    res = lsm("plan", study_file(tmp_path, big, file="strip.toml"), "--max-memory", "1e6")
    assert res.returncode == 0 and "periodic strip" in res.stdout, res.stderr
    many = study_file(tmp_path, "[sweep]\nseed = {count = 200000}\n", file="many.toml")
    refused(lsm("plan", many), 2, "200,000 values", "--max-cases")


# -- the fuzz: plan over every key with hostile values ----------------------------------------
FUZZ_VALUES = ["nan", "inf", "-inf", "-1", "0", "1e300", "1e-300", "2147483648", '"5"',
               '"a\\u0000b"']  # fmt: skip
FUZZ_BASE = SCENE + "[voids]\ndiameter = 30e-6\n"


@pytest.mark.slow
def test_plan_over_every_key_and_hostile_value_is_a_message_or_a_plan(tmp_path):
    """The real Typer app, in one process (a process per call would take minutes): every key,
    swept and (for the top level) set, with each hostile value: exit 0 or 2, no traceback."""
    script = tmp_path / "fuzz.py"
    script.write_text(
        f"""
import json, sys, traceback
from pathlib import Path
from typer.testing import CliRunner
from lsmstudy.cli import app
from lsmstudy.model.case import all_keys
base, values, tmp = {FUZZ_BASE!r}, {FUZZ_VALUES!r}, Path({str(tmp_path)!r})
runner, bad, n = CliRunner(), [], 0
for key in all_keys():
    for v in values:
        for body in ([f"{{key}} = {{v}}\\n" + base] if "." not in key else []) + [
            base + "[sweep]\\n" + f'"{{key}}" = [{{v}}]\\n'
        ]:
            p = tmp / "f.toml"
            p.write_text(body)
            r = runner.invoke(app, ["plan", str(p)])
            n += 1
            if r.exception is not None and not isinstance(r.exception, SystemExit):
                bad.append([key, v, "".join(traceback.format_exception(r.exception))[-400:]])
            elif r.exit_code not in (0, 2) or (r.exit_code == 2 and "error: " not in r.output):
                bad.append([key, v, f"exit {{r.exit_code}}: {{r.output[-300:]}}"])
print(json.dumps({{"n": n, "bad": bad}}))
"""
    )
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    found = json.loads(out.stdout.strip().splitlines()[-1])
    assert found["n"] > 400
    assert found["bad"] == [], "\n".join(map(str, found["bad"]))


@pytest.mark.slow
def test_a_damaged_study_nc_or_case_file_is_said_as_a_read(owned, tmp_path):
    """status and report on a truncated or empty study.nc raised an HDF error's traceback, and
    report on a damaged case file said it could not write the report (issue 36)."""
    _, path, _ = owned
    copy = tmp_path / "copy"
    shutil.copytree(path.parent, copy)
    path = copy / path.name
    study = load_study(path)
    nc = study.output / "study.nc"
    intact = nc.read_bytes()
    for damage in (lambda: nc.write_bytes(intact[: len(intact) // 2]), lambda: nc.write_text("")):
        damage()
        st = lsm("status", path)
        assert "Traceback" not in st.stdout + st.stderr, st.stderr
        assert st.returncode == 0 and "cannot be read (truncated or damaged)" in st.stdout
        refused(lsm("report", path), 6, "cannot read", "truncated or damaged", "lsmstudy run")
    nc.write_bytes(intact)
    victim = study.cases[0]
    case_file = study.case_file(victim.id)
    case_file.write_bytes(case_file.read_bytes()[:1000])
    refused(lsm("report", path, "--case", victim.id), 6, "cannot read", case_file.name)
    st = lsm("status", path)
    assert "1 corrupt" in st.stdout and "no summary table while 1 case file is corrupt" in st.stdout
