"""The kernels as plain Python (NUMBA_DISABLE_JIT=1), and numba's on-disk cache under concurrency.

Both run fresh Python processes: numba reads NUMBA_DISABLE_JIT and its cache folder when it is
first imported, so neither can be changed inside this test process.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from helpers import TIMING

from lsmstudy.run.simulate import WARM_UP_CASE

ROOT = Path(__file__).resolve().parent.parent

# The kernel-level tests, cheap enough as Python: 34 s of CPU in all (50 s on a busy machine).
# Chosen by measuring, one by one, their time and the kernel lines they reach as Python: together
# they reach 560 of the 565 statements in the kernels' function bodies. The whole runs of
# test_dynamics and test_shielding take from 20 s to minutes each as Python; the momentum run
# with contacts, friction and rotation (18 s) reaches no kernel line these do not.
# Node ids, not -k: a renamed test makes pytest fail ("not found") instead of silently
# dropping it from the run.
PURE_PYTHON_TESTS = [
    "tests/test_bonds.py",
    "tests/test_fracture.py",
    "tests/test_boundary.py::test_the_piston_work_is_what_the_strip_holds_plus_what_the_rear_absorbs",
    "tests/test_boundary.py::test_a_matched_rear_dashpot_takes_the_piston_power_and_reflects_nothing",
    "tests/test_dynamics.py::test_head_on_contact_exchanges_velocities_and_keeps_energy",
    "tests/test_dynamics.py::test_time_step_above_the_stability_limit_is_refused_with_both_numbers",
    # the golden case's loop twice, with buffers that must grow: about 36 s as Python
    "tests/test_core.py::test_pair_buffers_too_small_stop_the_loop_which_resumes_with_the_same_numbers",
]


def run_python(args, env_changes, timeout, **kw):
    env = dict(os.environ)
    for k, v in env_changes.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    # this checkout's lsmstudy, whatever the virtualenv has installed
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return subprocess.run(
        [sys.executable, *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        **kw,
    )


# How many of the kernel modules' own functions are numba dispatchers, and how many plain Python
KERNEL_FUNCTIONS = """
import importlib, inspect, pkgutil
from numba.core.dispatcher import Dispatcher
import lsmstudy.kernels as k
names = [m.name for m in pkgutil.iter_modules(k.__path__)]
mods = [importlib.import_module(f"lsmstudy.kernels.{name}") for name in names]
own = [o for m in mods for o in vars(m).values() if getattr(o, "__module__", None) == m.__name__]
print(sum(isinstance(o, Dispatcher) for o in own), sum(inspect.isfunction(o) for o in own))
"""


def kernel_functions(env_changes):
    """(jitted, plain) counts of the kernel modules' functions in a fresh process."""
    probe = run_python(["-c", KERNEL_FUNCTIONS], env_changes, timeout=60)
    assert probe.returncode == 0, probe.stderr
    jitted, plain = map(int, probe.stdout.split())
    return jitted, plain


# over 60 s on a loaded machine (40 s quiet, 153 s loaded; 2026-12-25): the kernel tests again with
# NUMBA_DISABLE_JIT=1, the kernels' bodies run as Python (their coverage, STYLE.md)
@pytest.mark.slow
def test_kernel_tests_pass_with_the_jit_disabled():
    no_jit = {"NUMBA_DISABLE_JIT": "1"}
    # the switch does reach the kernels: they are plain Python functions, so coverage sees them
    jitted, _ = kernel_functions({"NUMBA_DISABLE_JIT": None})
    assert jitted >= 5  # with the jit on, the probe does see dispatchers
    jitted_off, plain_off = kernel_functions(no_jit)
    assert jitted_off == 0 and plain_off >= jitted

    run = run_python(
        ["-m", "pytest", "-q", "-p", "no:cacheprovider", *PURE_PYTHON_TESTS],
        no_jit,
        timeout=300,
    )
    tail = run.stdout[-3000:] + run.stderr[-2000:]
    assert run.returncode == 0, tail
    # each listed test ran: with test_bonds and test_fracture whole, at least 20
    summary = run.stdout.strip().splitlines()[-1]
    n_passed = int(summary.split(" passed")[0].split()[-1])
    assert n_passed >= 20 and "skipped" not in summary, summary


# the tiny scene of run.simulate.warm_up: it touches every kernel of its variant
TINY_CASE = WARM_UP_CASE

# Each process imports lsmstudy (no compiling yet: the kernels compile on first call), says it
# is ready, waits for the go, then runs the tiny case and writes its dataset.
CASE_SCRIPT = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    import lsmstudy, lsmstudy.run.simulation
    ready, go, out = map(Path, sys.argv[1:4])
    ready.touch()
    while not go.exists():
        time.sleep(0.01)
    lsmstudy.simulate({case!r}, threads=1).to_netcdf(out)
    Path(str(out) + ".where").write_text(lsmstudy.__file__)
    """
).format(case=TINY_CASE)


def start_case(tmp, name, cache_home, root=ROOT):
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)  # lsmstudy's own folder under XDG_CACHE_HOME
    env.pop("NUMBA_DISABLE_JIT", None)
    env["XDG_CACHE_HOME"] = str(cache_home)
    env["LSMSTUDY_NUMBA_CACHE"] = "1"
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(root), env.get("PYTHONPATH")]))
    args = [str(tmp / f"{name}.ready"), str(tmp / "go"), str(tmp / f"{name}.nc")]
    return subprocess.Popen(
        [sys.executable, "-c", CASE_SCRIPT, *args],
        cwd=root,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def finish(proc, timeout=1200):
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    assert proc.returncode == 0, err[-3000:]


def physics(path):
    # the raw numbers: compared as they are stored, time and all
    with xr.open_dataset(path, decode_times=False) as ds:
        ds.load()
    return ds


# up to 60 s and more (53 s quiet, 239 s loaded; 2026-12-25): two processes fill an empty cache at
# once (one compiles the default variant cold, the other waits and loads), then a copy of the
# package loads it: the cold compile is the cost (issue 34 cuts it)
@pytest.mark.slow
def test_two_processes_filling_a_cold_cache_at_once_agree_and_a_third_loads_from_it(
    tmp_path, monkeypatch
):
    # the third runs from a copy of the package at another path, with fresh file times (a
    # second clone): the kernels are filed by content (kernels.jit._shared_locator), so it
    # compiles nothing either
    from lsmstudy.kernels.cache import cache_dir

    cache_home = tmp_path / "cache"
    monkeypatch.setenv("XDG_CACHE_HOME", str(cache_home))
    folder = cache_dir()  # where the processes below must put it
    cache_home.mkdir()
    procs = [start_case(tmp_path, name, cache_home) for name in ("a", "b")]
    deadline = time.monotonic() + 120
    while not all((tmp_path / f"{n}.ready").exists() for n in "ab"):
        for p in procs:
            if p.poll() is not None:
                finish(p)  # it died before the go: show why
        assert time.monotonic() < deadline, "the two processes did not start"
        time.sleep(0.05)
    cache_files = list(cache_home.rglob("*.nbi"))
    assert not cache_files  # cold: nothing compiled before the go
    (tmp_path / "go").touch()
    for p in procs:
        finish(p)

    # one folder, named by the kernels' source, holds the index and the machine code
    assert [p for p in cache_home.rglob("*.nbi") if folder not in p.parents] == []
    index = list(folder.rglob("*.nbi"))
    machine_code = {p: p.stat().st_mtime_ns for p in folder.rglob("*.nbc")}
    assert index and machine_code, sorted(p.name for p in cache_home.rglob("*"))
    assert (folder / ".warm-r1d1").exists()  # the marker of every checkout of this source

    clone = tmp_path / "clone"
    shutil.copytree(
        ROOT / "lsmstudy", clone / "lsmstudy", ignore=shutil.ignore_patterns("__pycache__")
    )
    third = start_case(tmp_path, "c", cache_home, root=clone)
    finish(third)
    assert (tmp_path / "c.nc.where").read_text().startswith(str(clone))  # the copy ran

    a, b, c = (physics(tmp_path / f"{n}.nc") for n in "abc")
    for name in a.data_vars:
        if name not in TIMING:
            np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
            np.testing.assert_array_equal(a[name].values, c[name].values, err_msg=name)
    assert a.sizes["time"] > 2 and len(a.data_vars) > 10  # there is a record to compare
    cold = min(float(a.compile_time), float(b.compile_time))
    warm = float(c.compile_time)
    # compiling takes tens of seconds; loading the cache a second or two
    assert cold > 5.0, cold
    assert warm < 0.25 * cold, (warm, cold)
    # the third process only read the cache: it wrote no new machine code
    assert {p: p.stat().st_mtime_ns for p in folder.rglob("*.nbc")} == machine_code


HOLD = textwrap.dedent(
    """
    import fcntl, sys, time
    with open(sys.argv[1], "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        print("held", flush=True)
        time.sleep(float(sys.argv[2]))
    """
)


def test_a_compile_waits_while_another_process_holds_the_cache_folder():
    """Numba's cache is not safe for two processes compiling the same functions at once (a
    folder so filled made a kernel segfault on every later load): kernels.jit takes the cache
    folder's lock around every entry into numba's compiler. Here another process holds it for
    3 s: a compile in this one waits for it, and the next one, with the lock free, does not."""
    import numba

    from lsmstudy.kernels import jit

    if not jit.CACHE:
        pytest.skip("the kernel cache is off")
    assert jit.LOCKED  # on this platform (it has fcntl), with the cache on
    lock = Path(numba.config.CACHE_DIR) / ".compile.lock"
    lock.parent.mkdir(parents=True, exist_ok=True)
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(lock), "3"], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        t0 = time.monotonic()
        assert numba.njit(lambda v: v + 1)(41) == 42  # a new function: numba compiles it
        waited = time.monotonic() - t0
    finally:
        holder.wait(timeout=30)
    assert waited > 2.0, waited  # it waited for the other process (without the lock: ~0.1 s)
    t0 = time.monotonic()
    assert numba.njit(lambda v: v * 2)(21) == 42
    assert time.monotonic() - t0 < 2.0  # the lock was given back: no wait, no self-deadlock


# Two closures of one qualified name (the bond passes of bonds._bond_pass, one per flag), each
# called by a cached kernel compiled in a process of its own, then both loaded in a third.
COLLIDING = textwrap.dedent(
    """
    import os
    if os.environ.get("UNIQUE") == "1":
        import lsmstudy.kernels.jit  # noqa: F401 (installs the per-process symbol names)
    import numba as nb


    def _make(flag):
        @nb.njit(parallel=True)
        def inner(x):
            for i in nb.prange(x.shape[0]):
                x[i] = x[i] + 1.0 if flag else x[i] - 1.0

        return inner


    up, down = _make(True), _make(False)


    @nb.njit(cache=True)
    def a(x):
        up(x)
        return x.sum()


    @nb.njit(cache=True)
    def b(x):
        down(x)
        return x.sum()
    """
)


def _colliding(tmp_path, unique: str) -> list[str]:
    """Compile a in one process, b in another (into one cache), then load and call both."""
    (tmp_path / "colliding.py").write_text(COLLIDING)
    env = {**os.environ, "UNIQUE": unique, "NUMBA_CACHE_DIR": str(tmp_path / f"cache{unique}")}
    env.pop("NUMBA_DISABLE_JIT", None)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), str(ROOT)])
    out = []
    for call in ("a(z)", "b(z)", "(a(z), b(w))"):
        code = (
            "import numpy as np; from colliding import a, b; z, w = np.zeros(100), np.zeros(100); "
            f"print({call})"
        )
        res = subprocess.run(
            [sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True
        )
        assert res.returncode == 0, res.stderr[-2000:]
        out.append(res.stdout.strip())
    return out


def test_two_processes_name_their_closures_apart_so_a_third_loads_both_right(tmp_path):
    """numba numbers a compiled function's symbol from a counter that starts at 1 in every
    process: two closures of one name compiled in two processes got one symbol, and a third
    process that loaded both kernels from the cache ran one closure for both (seen with
    numba 0.68: b gave +100 for -100; with every variant of the bond pass, an abort). With the
    counter started at random in each process (kernels.jit), each kernel runs its own."""
    assert _colliding(tmp_path, "1") == ["100.0", "-100.0", "(100.0, -100.0)"]
