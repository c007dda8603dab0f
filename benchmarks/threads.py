"""Threads on a loaded machine (issue 22 item 5): a case on one thread, on two held, and on two
governed (run.threads.Governor), with and without a busy process beside it.

    python benchmarks/threads.py [--repeats 3] [--busy 1]

Each run is a fresh process (numba's cache warm: run any case once first), the three settings
alternated in every round. ``--busy N`` starts N processes that spin on a core each for the
loaded half of the rounds. Prints each run's wall time of the loop and the steps' mean thread
count, then the medians.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

# the paper's regime at a size that runs some seconds on one thread: porous, fracturing
CASE = {
    "sample": {"length": 0.6e-3, "width": 0.2e-3, "particle_diameter": 10e-6},
    "drive": {"kind": "flyer", "thickness": 0.2e-3, "velocity": 600.0},
    "voids": {"porosity": 0.2, "diameter": 40e-6},
    "numerics": {"end_time": 150e-9},
    "outputs": {"n_probes": 3},
    "seed": 1,
}

SNIPPET = """
import json, sys
import lsmstudy
ds = lsmstudy.simulate(json.loads(sys.argv[1]), threads=int(sys.argv[2]))
print(json.dumps({"loop": float(ds.loop_time), "threads": float(ds.attrs["threads"]),
                  "steps": int(ds.n_steps), "particles": int(ds.n_particles)}))
"""

SETTINGS = {"1 thread": (1, "1"), "2 held": (2, "0"), "2 governed": (2, "1")}


def run(threads: int, governor: str) -> dict:
    env = {**os.environ, "LSMSTUDY_GOVERNOR": governor}
    out = subprocess.run(
        [sys.executable, "-c", SNIPPET, json.dumps(CASE), str(threads)],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--busy", type=int, default=1, help="spinning processes in the loaded runs")
    args = ap.parse_args()
    results: dict = {}
    for loaded in (False, True):
        spinners = []
        if loaded:
            spinners = [
                subprocess.Popen([sys.executable, "-c", "while True: pass"])
                for _ in range(args.busy)
            ]
        try:
            for r in range(args.repeats):
                for name, (threads, governor) in SETTINGS.items():
                    m = run(threads, governor)
                    results.setdefault((loaded, name), []).append(m)
                    print(
                        f"{'loaded' if loaded else 'quiet '} round {r + 1} {name:>10}: loop "
                        f"{m['loop']:6.2f} s, mean threads {m['threads']:.2f} "
                        f"({m['particles']} particles, {m['steps']} steps)",
                        flush=True,
                    )
        finally:
            for p in spinners:
                p.kill()
    print("medians (loop seconds; mean threads):")
    for loaded in (False, True):
        one = statistics.median(m["loop"] for m in results[(loaded, "1 thread")])
        for name in SETTINGS:
            ms = results[(loaded, name)]
            loop = statistics.median(m["loop"] for m in ms)
            thr = statistics.median(m["threads"] for m in ms)
            print(
                f"  {'loaded' if loaded else 'quiet '} {name:>10}: {loop:6.2f} s "
                f"({one / loop:.2f}x one thread's speed), mean threads {thr:.2f}"
            )


if __name__ == "__main__":
    main()
