"""Set-up cost of a large porous case, stage by stage (issue 22, item 4).

The scene: alumina, d = 10 um, 10 % porosity of 50 um voids, a flyer of the target's material a
quarter of the sample's length thick, 2 mm wide (200 columns); the length is chosen for about
0.2M, 1M and 4M particles. The stages are what a run pays before its first step and at its end,
each timed on its own:

- ``scene``: ``resolve_case`` + ``build_scene`` (lattice, voids and their rims, the clock and
  its stability limit), with ``voids`` (``place_voids`` with the rims) and ``clock`` (the
  stability limits) its parts;
- ``simulation``: ``Simulation(scene)`` (the state's bundles, the target bonds);
- ``recorder``: ``Recorder(sim)`` (the probes);
- ``rims``: ``diagnostics.VoidRims(sim)``;
- ``contacts``: the first ``recompute_forces`` (the first contact search, then one force pass);
- ``assess``: one ``diagnostics.assess`` (the settling checks' cost, each);
- ``end``: ``end_state`` and ``failure_modes`` on the initial state.

``total`` is the wall time of them all. The kernels are compiled (or loaded from the cache) by
a warm-up before anything is timed, and every run is a fresh process on one numba thread.

    python benchmarks/setup.py --tree before=/work/wt-setup-before --tree after=. \\
        --sizes 0.2,1,4 --repeat 3

runs each size's trees alternating (before, after, before, after, ...) and prints the medians
as a markdown table. ``--max-before-4m 1`` runs the first tree's 4M case once only, after
everything else.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time

WIDTH = 2e-3
D = 10e-6
STAGES = ("voids", "clock", "scene", "simulation", "recorder", "rims", "contacts", "assess", "end")


def case_for(millions: float) -> dict:
    """A porous case of about ``millions`` M particles: 2 mm wide, its length chosen for it."""
    h = math.sqrt(3.0) / 2.0 * D
    n_cols = round(WIDTH / D)
    # target sites * 0.9 + flyer sites (a quarter of the target's rows) = the count
    n_rows = millions * 1e6 / (n_cols * (0.9 + 0.25))
    length = round(n_rows) * h
    return {
        "material": {"preset": "alumina"},
        "sample": {"length": length, "width": WIDTH, "particle_diameter": D, "rear": "free"},
        "drive": {"kind": "flyer", "thickness": 0.25 * length, "velocity": 200.0},
        "voids": {"porosity": 0.1, "diameter": 50e-6},
        "numerics": {"time_step_factor": 0.1, "end_time": 1e-9},
        "outputs": {"n_probes": 9},
        "seed": 1,
    }


def measure(millions: float) -> dict:
    """One set-up of the case of ``millions`` M particles, stage by stage (s)."""
    import numpy as np

    import lsmstudy
    import lsmstudy.model.microstructure as micro
    import lsmstudy.model.scene as scene_mod
    from lsmstudy.model.case import resolve_case
    from lsmstudy.run.diagnostics import VoidRims, assess, end_state
    from lsmstudy.run.failure import failure_modes
    from lsmstudy.run.recorder import Recorder
    from lsmstudy.run.simulate import warm_up
    from lsmstudy.run.simulation import Simulation
    from lsmstudy.run.threads import numba_threads

    with numba_threads(1):
        warm_up()
    out = dict.fromkeys(STAGES, 0.0)

    def timed(module, name, stage):
        inner = getattr(module, name)

        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return inner(*a, **k)
            finally:
                out[stage] += time.perf_counter() - t0

        setattr(module, name, wrapper)

    timed(micro, "place_voids", "voids")
    timed(scene_mod, "clock", "clock")
    case = case_for(millions)
    with numba_threads(1):
        t0 = time.perf_counter()
        sc = scene_mod.build_scene(resolve_case(case))
        t1 = time.perf_counter()
        sim = Simulation(sc, threads=1)
        t2 = time.perf_counter()
        rec = Recorder(sim)
        t3 = time.perf_counter()
        rims = VoidRims(sim)
        t4 = time.perf_counter()
        sim.recompute_forces()
        t5 = time.perf_counter()
        state = assess(sim, rims)
        t6 = time.perf_counter()
        data, coords = {}, {}
        end_state(sim, state, data, coords)
        failure_modes(sim, state, data, coords)
        t7 = time.perf_counter()
    del rec
    out.update(
        scene=t1 - t0,
        simulation=t2 - t1,
        recorder=t3 - t2,
        rims=t4 - t3,
        contacts=t5 - t4,
        assess=t6 - t5,
        end=t7 - t6,
    )
    out["total"] = t7 - t0
    out["particles"] = int(np.count_nonzero(sc.present))
    out["n_voids"] = int(sc.microstructure.voids.n_voids)
    out["rim_bonds"] = int(rims.bonds.size)
    out["source"] = os.path.dirname(os.path.dirname(lsmstudy.__file__))
    return out


def run_tree(tree: str, millions: float) -> dict:
    tree = os.path.abspath(tree)
    env = dict(os.environ, PYTHONPATH=tree, NUMBA_NUM_THREADS="1")
    here = os.path.dirname(os.path.abspath(__file__))
    code = (
        f"import json, sys; sys.path.insert(0, {here!r}); import setup as s; "
        f"print('RESULT', json.dumps(s.measure({millions!r})))"
    )
    # run from the tree itself: python -c puts the working directory first on the path
    p = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=tree, capture_output=True, text=True, check=False
    )
    if p.returncode:
        raise RuntimeError(f"{tree} at {millions}M failed:\n{p.stderr[-3000:]}")
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    res = json.loads(line[7:])
    if os.path.realpath(res["source"]) != os.path.realpath(tree):
        raise RuntimeError(f"{tree}: lsmstudy was imported from {res['source']}")
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", action="append", required=True, help="NAME=PATH of a source tree")
    ap.add_argument("--sizes", default="0.2,1,4", help="M particles, comma-separated")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--max-before-4m", type=int, default=None, help="runs of the first tree at sizes >= 4M"
    )
    ap.add_argument("--json", help="write every run's numbers here")
    ap.add_argument("--from-json", help="print the table of a --json file; run nothing")
    args = ap.parse_args()
    trees = [t.split("=", 1) for t in args.tree]
    sizes = [float(s) for s in args.sizes.split(",")]
    runs: dict = {}
    if args.from_json:
        with open(args.from_json) as f:
            for key, v in json.load(f).items():
                name, m = key.rsplit(" ", 1)
                runs[(name, float(m))] = v
        table(runs, sizes, trees)
        return
    jobs, last = [], []
    for m in sizes:
        for r in range(args.repeat):
            for k, (name, path) in enumerate(trees):
                if k == 0 and m >= 4 and args.max_before_4m is not None:
                    # the slow tree's largest size: its runs last, so the rest is never waiting
                    if r < args.max_before_4m:
                        last.append((m, r, name, path))
                    continue
                jobs.append((m, r, name, path))
    for m, r, name, path in jobs + last:
        res = run_tree(path, m)
        runs.setdefault((name, m), []).append(res)
        print(
            f"{name} {m}M run {r + 1}: total {res['total']:.2f} s "
            + " ".join(f"{s} {res[s]:.2f}" for s in STAGES),
            file=sys.stderr,
            flush=True,
        )
        if args.json:  # as it goes: a long run's numbers survive its interruption
            with open(args.json, "w") as f:
                json.dump({f"{n} {mm}": v for (n, mm), v in runs.items()}, f, indent=1)
    table(runs, sizes, trees)


def table(runs: dict, sizes: list, trees: list) -> None:
    cols = ("total", *STAGES)
    print("| tree | particles | voids | runs | " + " | ".join(cols) + " |")
    print("| --- " * (4 + len(cols)) + "|")
    for m in sizes:
        for name, _ in trees:
            rs = runs.get((name, m), [])
            if not rs:
                continue
            med = {c: statistics.median(r[c] for r in rs) for c in cols}
            print(
                f"| {name} | {rs[0]['particles']:,} | {rs[0]['n_voids']:,} | {len(rs)} | "
                + " | ".join(f"{med[c]:.2f}" for c in cols)
                + " |"
            )


if __name__ == "__main__":
    main()
