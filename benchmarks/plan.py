"""Planning 10,000 cases (issue 22, item 2): `lsmstudy plan`'s wall time, tree against tree,
and where it goes (benchmarks/README.md, "Planning 10,000 cases").

    python benchmarks/plan.py --tree before=/tmp/base --tree after=. --rounds 5
    python benchmarks/plan.py --stages --tree before=/tmp/base --tree after=.

Each run is a fresh process of the venv's ``lsmstudy`` with ``PYTHONPATH`` the tree (a
checkout, or ``git archive <commit> lsmstudy | tar -x -C /tmp/base``), its output thrown away;
the trees alternate within each round. ``--stages`` runs the command once per tree in one
process with its parts wrapped, and prints their seconds (the parts overlap: describe_cases
holds the stability limit and the void placements).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
STUDY = HERE / "plan-10k.toml"
BIN = Path(sys.executable).parent / "lsmstudy"

# run in the tree's process: the command with its parts wrapped (a part the tree lacks is left)
STAGES = r"""
import contextlib, io, json, sys, time
t0 = time.perf_counter()
import typer  # noqa: F401
t1 = time.perf_counter()
import lsmstudy.cli as cli
t2 = time.perf_counter()
marks = {}
def wrap(mod, name, label):
    if not hasattr(mod, name):
        return
    f = getattr(mod, name)
    def timed(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            marks[label] = marks.get(label, 0.0) + time.perf_counter() - t
    setattr(mod, name, timed)
t = time.perf_counter()
import typer.core
import lsmstudy.model.clock as clock
import lsmstudy.model.scene as scene
import lsmstudy.study.cost as cost
import lsmstudy.study.provenance  # noqa: F401
import lsmstudy.study.spec as spec
marks["import spec, cost, scene, provenance (numpy)"] = time.perf_counter() - t
wrap(typer.core, "build_runtime_param", "typer's parameter coercion (imports pydantic)")
wrap(spec, "load_study", "load_study")
wrap(spec, "case_id", "load_study: case_id")
wrap(cost, "describe_cases", "describe_cases")
wrap(clock, "max_time_step_factor", "describe_cases: the stability limit")
wrap(scene, "place_voids", "describe_cases: void placements")
wrap(scene, "removed_sites", "describe_cases: void placements")
wrap(cost, "flyer_notes", "flyer_notes")
sys.argv = ["lsmstudy", "plan", sys.argv[1]]
t3 = time.perf_counter()
with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
    try:
        cli.app()
    except SystemExit:
        pass
t4 = time.perf_counter()
out = {"import typer": t1 - t0, "import lsmstudy.cli (the rest)": t2 - t1}
out.update(marks)
out["the command (app())"] = t4 - t3
out["total (in the process)"] = t4 - t0
print(json.dumps(out))
"""


def env_for(tree: Path) -> dict:
    return {**os.environ, "PYTHONPATH": str(tree)}


def run_once(tree: Path, study: Path) -> float:
    t = time.perf_counter()
    subprocess.run(
        [str(BIN), "plan", str(study)],
        env=env_for(tree),
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return time.perf_counter() - t


def stages(tree: Path, study: Path) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", STAGES, str(study)],
        env=env_for(tree),
        cwd="/",  # not the tree's folder: PYTHONPATH alone picks the tree
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", action="append", default=[], help="name=path (repeatable)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--study", type=Path, default=STUDY)
    ap.add_argument("--stages", action="store_true", help="where the time goes, one run each")
    args = ap.parse_args()
    trees = [(t.split("=", 1)[0], Path(t.split("=", 1)[1]).resolve()) for t in args.tree]
    trees = trees or [("this", HERE.parent)]
    study = args.study.resolve()
    if args.stages:
        for name, tree in trees:
            print(f"{name} ({tree}):")
            for part, seconds in stages(tree, study).items():
                print(f"  {part}: {seconds:.3f} s")
        return
    runs = {name: [] for name, _ in trees}
    for r in range(args.rounds):
        for name, tree in trees:
            runs[name].append(run_once(tree, study))
            load = os.getloadavg()[0]
            print(f"round {r + 1} {name}: {runs[name][-1]:.2f} s (load {load:.2f})", flush=True)
    print("\n| tree | runs (s) | median |\n| --- | --- | --- |")
    for name, times in runs.items():
        cells = ", ".join(f"{t:.2f}" for t in times)
        print(f"| {name} | {cells} | **{statistics.median(times):.2f} s** |")


if __name__ == "__main__":
    main()
