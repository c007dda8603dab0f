"""Numba compile time on first use, and the cold start a user waits for.

    python benchmarks/compile.py            # the warm-up: cache off, into an empty cache, from it
    python benchmarks/compile.py --run      # a whole cold `lsmstudy run studies/quick.toml`
    python benchmarks/compile.py --run --tree /path/to/other/checkout   # the same for another
    python benchmarks/compile.py --beside /path/to/other/checkout   # both cold warm-ups at once

The warm-up (``run.simulate.warm_up``, the tiny case that compiles every kernel of the default
variant, rotation and damping) runs in fresh
subprocesses: once with the cache off (a pure compile), once into an empty cache folder
(compile and write), once more from that folder (load).

``--run`` runs the quick study from an empty kernel cache (a fresh machine) in a temporary
folder, on 2 workers, and times from the command to the client's compile, to the first case
done, and to the end; then once more with the cache warm (``--force``), the same cases. With
``--tree`` the checkout at that path is imported instead (PYTHONPATH), for before and after.

``--beside`` runs the cold warm-up of this checkout and of another at the same time, each into
an empty cache on a core of its own (``taskset``) with one numba thread: before and after under
the same load, as this shared machine needs. A checkout whose ``warm_up`` takes variants warms
up the default one (what a study of default cases compiles); an older one compiles them all.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SNIPPET = "from lsmstudy.run.simulate import warm_up; print(f'{warm_up():.2f}')"
ROOT = Path(__file__).resolve().parent.parent


def timed(env: dict) -> float:
    out = subprocess.run(
        [sys.executable, "-c", SNIPPET], env=env, check=True, capture_output=True, text=True
    )
    return float(out.stdout.strip().splitlines()[-1])


def warm_up_times() -> None:
    base = dict(os.environ)
    base.pop("NUMBA_CACHE_DIR", None)
    with tempfile.TemporaryDirectory() as cache:
        no_cache = timed({**base, "LSMSTUDY_NUMBA_CACHE": "0"})
        first = timed({**base, "XDG_CACHE_HOME": cache})
        second = timed({**base, "XDG_CACHE_HOME": cache})
    print(
        f"compile, cache off: {no_cache:.1f} s; first use with an empty cache: {first:.1f} s; "
        f"from the cache: {second:.1f} s"
    )


def cold_run(tree: Path, cache: str, folder: Path, force: bool = False) -> dict:
    """One `lsmstudy run` of the quick study; seconds from the command to each milestone."""
    env = {**os.environ, "XDG_CACHE_HOME": cache, "PYTHONPATH": str(tree)}
    env.pop("NUMBA_CACHE_DIR", None)
    cmd = [sys.executable, "-c", "from lsmstudy.cli import app; app()", "run", "quick.toml"]
    cmd += ["--workers", "2"] + (["--force"] if force else [])
    t0 = time.perf_counter()
    p = subprocess.Popen(
        cmd, cwd=folder, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    marks: dict[str, float] = {}
    for line in p.stdout:
        now = time.perf_counter() - t0
        if line.startswith("compiled in"):
            marks["compiled"] = now
        if "cases to run" in line:
            marks["submitted"] = now
        m = re.search(r"\] (\d+) done", line)
        if m and int(m.group(1)) >= 1 and "first case" not in marks:
            marks["first case"] = now
    p.wait()
    marks["end"] = time.perf_counter() - t0
    if p.returncode:
        raise SystemExit(f"lsmstudy run failed ({p.returncode}) in {folder}")
    return marks


def run_times(tree: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder, cache = Path(tmp) / "study", str(Path(tmp) / "cache")
        folder.mkdir()
        shutil.copy(ROOT / "studies" / "quick.toml", folder / "quick.toml")
        cold = cold_run(tree, cache, folder)
        warm = cold_run(tree, cache, folder, force=True)
    for name, marks in (("cold cache", cold), ("warm cache", warm)):
        print(f"{tree} {name}: " + ", ".join(f"{k} {v:.1f} s" for k, v in marks.items()))


def beside(other: Path) -> None:
    trees = {"this": ROOT, "other": other}
    with tempfile.TemporaryDirectory() as tmp:
        procs = {}
        t0 = time.perf_counter()
        for core, (name, tree) in enumerate(trees.items()):
            env = {**os.environ, "XDG_CACHE_HOME": str(Path(tmp) / name), "PYTHONPATH": str(tree)}
            env["NUMBA_NUM_THREADS"] = "1"
            env.pop("NUMBA_CACHE_DIR", None)
            cmd = ["taskset", "-c", str(core % (os.cpu_count() or 1)), sys.executable, "-c"]
            procs[name] = subprocess.Popen(
                [*cmd, SNIPPET], cwd=tmp, env=env, stdout=subprocess.PIPE, text=True
            )
        for name, proc in procs.items():
            out, _ = proc.communicate()
            if proc.returncode:
                raise SystemExit(f"the warm-up of {trees[name]} failed ({proc.returncode})")
            print(f"{trees[name]}: cold warm-up {float(out.strip().splitlines()[-1]):.1f} s")
        print(f"both done {time.perf_counter() - t0:.1f} s after the start")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", action="store_true", help="a whole cold lsmstudy run")
    ap.add_argument("--tree", type=Path, default=ROOT, help="the checkout to import")
    ap.add_argument("--beside", type=Path, help="another checkout, compiled at the same time")
    args = ap.parse_args()
    if args.beside:
        beside(args.beside.resolve())
    elif args.run:
        run_times(args.tree.resolve())
    else:
        warm_up_times()


if __name__ == "__main__":
    main()
