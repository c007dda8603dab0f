"""The study platform end to end, through the real CLI: run, resume, failures, dask, report."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import netCDF4
import numpy as np
import pytest

from lsmstudy.run.dataset import open_dataset
from lsmstudy.study.reader import open_study
from lsmstudy.study.runner import StudyLock
from lsmstudy.study.spec import load_study

BIN = Path(sys.executable).parent
LSM = str(BIN / "lsmstudy")

TINY = """
[study]
name = "tiny"
output = "{out}"
[sample]
length = {length}
width = 0.1e-3
particle_diameter = 10e-6
[drive]
kind = "flyer"
thickness = 0.1e-3
velocity = 400.0
[voids]
diameter = 30e-6
[outputs]
n_probes = 1
[sweep]
"""

pytestmark = pytest.mark.slow


def write_study(tmp_path, sweep, length=0.3e-3, name="s.toml"):
    out = tmp_path / "results"
    path = tmp_path / name
    path.write_text(TINY.format(out=out, length=length) + sweep)
    return path, out


def lsm(*args, **kw):
    return subprocess.run([LSM, *map(str, args)], capture_output=True, text=True, **kw)


def test_end_to_end_run_status_report_and_the_combined_file(tmp_path):
    path, out = write_study(tmp_path, '"voids.porosity" = [0.0, 0.15]\nseed = {count = 2}\n')
    plan = lsm("plan", path)
    assert plan.returncode == 0, plan.stderr
    assert "4 cases" in plan.stdout and str(out / "cases") in plan.stdout
    assert not out.exists()  # plan runs nothing and writes nothing

    res = lsm("run", path, "--workers", "2")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "dashboard: http://" in res.stdout
    assert "4 cases done, 0 failed" in res.stdout
    assert "4 done, 0 failed, 0 running, 0 left" in res.stderr  # the progress line
    study = load_study(path)
    for c in study.cases:
        with open_dataset(study.case_file(c.id)) as ds:
            assert ds.attrs["case_id"] == c.id
            assert ds.attrs["case.voids.porosity"] == c.swept["voids.porosity"]
    assert (out / "study.toml").read_text() == path.read_text()

    # the combined file, read with netCDF4 itself
    with netCDF4.Dataset(out / "study.nc") as nc:
        assert nc.Conventions == "CF-1.8"
        assert nc.title == "lsmstudy study tiny"
        assert "lsmstudy run" in nc.history
        assert nc.study_file == path.read_text()
        for attr in ("lsmstudy_version", "git_commit", "numpy_version", "numba_version",
                     "xarray_version", "dask_version"):  # fmt: skip
            assert getattr(nc, attr)
        assert nc.dimensions["case"].size == 4
        for name in ("porosity", "seed", "status", "shielded_depth", "free_surface_velocity"):
            assert name in nc.variables, name
        for name, var in nc.variables.items():
            if var.dtype != str:
                assert "long_name" in var.ncattrs(), name
            if name not in ("case", "status", "message", "case_id", "end_reason"):
                assert "units" in var.ncattrs(), name
        assert list(nc.variables["status"][:]) == ["ok"] * 4
        np.testing.assert_allclose(nc.variables["porosity"][:], [0, 0, 0.15, 0.15])

    # the Python API: an N-dimensional grid over the swept parameters
    grid = open_study(path)
    assert grid["shielded_depth"].dims == ("porosity", "seed")
    assert grid["free_surface_velocity"].dims[:2] == ("porosity", "seed")
    assert grid.sizes["porosity"] == 2 and grid.sizes["seed"] == 2

    st = lsm("status", path)
    assert st.returncode == 0 and "4 done, 0 failed, 0 missing" in st.stdout

    rep = lsm("report", path)
    assert rep.returncode == 0, rep.stderr
    written = [Path(line.split(" ", 1)[1]) for line in rep.stdout.splitlines()
               if line.startswith("wrote ")]  # fmt: skip
    pngs = [p for p in written if p.suffix == ".png"]
    names = {p.stem for p in pngs}
    assert {"free_surface_velocity", "damage_profile", "shielding", "damage_fraction"} < names
    assert len(pngs) == 5 and any(n.startswith("damage_map_") for n in names)
    assert out / "report.md" in written
    for p in pngs:
        assert p.exists() and p.stat().st_size > 10_000 and p.parent == out

    again = lsm("run", path)  # nothing left to do
    assert again.returncode == 0
    assert "4 of 4 cases already done" in again.stdout


def test_bad_input_is_refused_before_anything_is_written(tmp_path):
    path, out = write_study(tmp_path, '"voids.porosity" = [0.1, 0.7]\n')
    res = lsm("run", path)
    assert res.returncode == 2
    assert f"{path}: sweep.voids.porosity: must be < 0.5, got 0.7" in res.stderr
    # a porosity the placement cannot reach is found before the run, too
    path, out = write_study(tmp_path, '"voids.porosity" = [0.1, 0.45]\n', name="t.toml")
    res = lsm("run", path)
    assert res.returncode == 2 and "cannot be reached" in res.stderr
    assert "voids.porosity = 0.45" in res.stderr
    assert not out.exists()


def test_a_failing_case_is_recorded_and_the_others_finish(tmp_path):
    # an energy tolerance no run can meet trips the validity guard in one case
    path, out = write_study(tmp_path, '"numerics.energy_tolerance" = [0.05, 1e-12, 0.04]\n')
    res = lsm("run", path, "--workers", "1")
    assert res.returncode == 1
    assert "local cluster: 1 worker x 2 numba threads each" in res.stdout  # the spare core
    study = load_study(path)
    bad = study.cases[1]
    assert f"failed {bad.id} (energy_error)" in res.stdout
    assert "2 cases done, 1 failed" in res.stdout
    rec = json.loads(study.failed_file(bad.id).read_text())
    assert rec["status"] == "energy_error" and "energy_tolerance" in rec["message"]
    assert "Traceback" in rec["traceback"] and "ModelValidityError" in rec["traceback"]
    for c in (study.cases[0], study.cases[2]):
        assert study.case_file(c.id).exists()
    with open_dataset(out / "study.nc") as ds:
        assert list(ds.status.values) == ["ok", "failed", "ok"]
        assert "energy error" in str(ds.message.values[1])
        assert np.isnan(float(ds.shielded_depth[1]))
    st = lsm("status", path)
    assert "2 done, 1 failed, 0 missing" in st.stdout and bad.id in st.stdout

    # --fail-fast stops at the first failure (the failing case first, one worker)
    path2, out2 = write_study(
        tmp_path, '"numerics.energy_tolerance" = [1e-12, 0.05, 0.04, 0.03]\n', name="ff.toml"
    )
    tmp_out = tmp_path / "ff"
    path2.write_text(path2.read_text().replace(str(out), str(tmp_out)))
    res = lsm("run", path2, "--workers", "1", "--fail-fast")
    assert res.returncode == 1
    done = list((tmp_out / "cases").glob("*.nc"))
    assert len(done) < 3


def test_two_runs_of_one_study_at_once_are_refused(tmp_path):
    path, out = write_study(tmp_path, "seed = [1, 2]\n")
    with StudyLock(out):
        res = lsm("run", path)
    assert res.returncode == 4
    assert "another run of this study is in progress" in res.stderr
    assert f"pid {os.getpid()}" in res.stderr
    assert not (out / "cases").exists()


def test_resume_after_kill_9_reruns_only_what_was_lost(tmp_path):
    # eight cases of a couple of seconds each, on one worker
    path, out = write_study(tmp_path, "seed = {count = 8}\n", length=1.0e-3)
    proc = subprocess.Popen(
        [LSM, "run", str(path), "--workers", "1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # so that the kill takes the workers too, as a crash would
    )
    cases = out / "cases"
    deadline = time.time() + 240
    while time.time() < deadline and len(list(cases.glob("*.nc"))) < 2:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    survivors = {p.name: p.stat().st_mtime_ns for p in cases.glob("*.nc")}
    assert 2 <= len(survivors) < 8, "the kill came too late to test anything"
    for p in cases.glob("*.nc"):  # everything that looks done opens
        with open_dataset(p) as ds:
            assert ds.sizes["time"] > 10

    res = lsm("run", path, "--workers", "1")
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"{len(survivors)} of 8 cases already done" in res.stdout
    assert f"{8 - len(survivors)} cases done" in res.stdout
    after = {p.name: p.stat().st_mtime_ns for p in cases.glob("*.nc")}
    assert len(after) == 8
    for name, mtime in survivors.items():
        assert after[name] == mtime  # finished cases were not rerun
    assert not list(cases.glob(".*.part"))
    for p in cases.glob("*.nc"):
        with open_dataset(p) as ds:
            assert ds.attrs["status"] == "ok"
    with open_dataset(out / "study.nc") as ds:
        assert list(ds.status.values) == ["ok"] * 8


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_run_on_a_separately_started_dask_scheduler_and_worker(tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = str(BIN / "dask")
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    sched = subprocess.Popen(
        [dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    worker = None
    try:
        worker = subprocess.Popen(
            [dask, "worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
             "--host", "127.0.0.1"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
            env=env,
        )  # fmt: skip
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(1, timeout=60)
        path, out = write_study(tmp_path, '"drive.velocity" = [200.0, 400.0]\n')
        res = lsm("run", path, "--scheduler", address)
        assert res.returncode == 0, res.stdout + res.stderr
        assert f"scheduler {address}: 1 worker" in res.stdout
        assert "2 cases done" in res.stdout
        assert "local cluster" not in res.stdout  # the separate worker ran them
        with open_dataset(out / "study.nc") as ds:
            assert list(ds.status.values) == ["ok", "ok"]
            np.testing.assert_allclose(ds.impact_velocity.values, [200.0, 400.0])
            # and ran them as asked: the faster flyer drives the free surface faster
            assert float(ds.free_surface_velocity.isel(case=1).max()) > float(
                ds.free_surface_velocity.isel(case=0).max()
            )
        # one swept parameter: the grid is one-dimensional along it
        assert open_study(path)["shielded_depth"].dims == ("impact_velocity",)
    finally:
        for p in (worker, sched):
            if p is not None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in (worker, sched):
            if p is not None:
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)


@pytest.mark.slow
def test_ctrl_c_keeps_finished_cases_says_so_and_exits_130(tmp_path):
    """Ctrl-C at a terminal (SIGINT to the command's process group: the client and its
    workers): exit 130, the interruption said, every case file that exists whole, the lock
    released, and a second run resumes from them (issue 23's leftover, issue 36 item 5)."""
    path, out = write_study(tmp_path, "seed = {count = 8}\n", length=1.0e-3)
    proc = subprocess.Popen(
        [LSM, "run", str(path), "--workers", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    cases = out / "cases"
    deadline = time.time() + 240
    while time.time() < deadline and len(list(cases.glob("*.nc"))) < 2:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, stdout[-2000:], stderr[-2000:])
    assert "interrupted: finished cases are kept; run again to resume" in stdout
    assert "Traceback" not in stderr, stderr[-3000:]
    kept = sorted(p.name for p in cases.glob("*.nc"))
    assert 2 <= len(kept) < 8, "the interrupt came too late to test anything"
    for p in cases.glob("*.nc"):
        with open_dataset(p) as ds:
            assert ds.sizes["time"] > 10
    with StudyLock(out):  # released: taken at once
        pass
    res = lsm("run", path, "--workers", "1")
    assert res.returncode == 0 and f"{len(kept)} of 8 cases already done" in res.stdout
