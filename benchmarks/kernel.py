"""Kernel speed: a dense elastic lattice of 400 x 400 particles carrying a pulse.

Prints particle-steps per second of the time loop (200 steps after a warm-up, median of 5) on
1 and on 2 threads, with rotation off (what ``rotation = "auto"`` picks for this y-uniform
elastic scene) and on (the full rotational model, for comparison with LAMMPS bpm/rotational).

    python benchmarks/kernel.py [--rows 400] [--cols 400] [--steps 200] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numba
import numpy as np

from lsmstudy.case import resolve_case
from lsmstudy.lattice import ROW_SPACING
from lsmstudy.scene import build_scene
from lsmstudy.simulation import Simulation

D = 10e-6


def make_simulation(rows: int, cols: int, rotation: bool) -> Simulation:
    case = {
        "sample": {
            "length": (rows - 1) * ROW_SPACING * D,
            "width": cols * D,
            "particle_diameter": D,
        },
        "drive": {"kind": "piston", "velocity": 50.0},
        "fracture": {"criterion": "none"},
        "numerics": {"rotation": rotation, "contacts": False},
        "outputs": {"n_probes": 0},
    }
    sim = Simulation(build_scene(resolve_case(case)))
    lat = sim.scene.lattice
    # a pulse in the middle of the sample on top of the piston drive
    sim.vx[:] += 5.0 * np.exp(-0.5 * ((lat.x - lat.x.mean()) / (20 * D)) ** 2)
    sim.recompute_forces()
    return sim


def measure(sim: Simulation, steps: int, repeats: int, threads: int) -> float:
    numba.set_num_threads(threads)
    sim.advance(20)  # warm-up (compilation is done by then)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.advance(steps)
        rates.append(sim.scene.n_particles * steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=400)
    ap.add_argument("--cols", type=int, default=400)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"numba {numba.__version__}, {numba.config.NUMBA_NUM_THREADS} threads available")
    for rotation in (False, True):
        sim = make_simulation(args.rows, args.cols, rotation)
        one = measure(sim, args.steps, args.repeats, 1)
        two = measure(sim, args.steps, args.repeats, 2)
        print(
            f"rotation {'on ' if rotation else 'off'}: {sim.scene.n_particles} particles, "
            f"{sim.n_bonds0} bonds; 1 thread {one / 1e6:.1f} M particle-steps/s, "
            f"2 threads {two / 1e6:.1f} M ({two / one:.2f}x)"
        )


if __name__ == "__main__":
    main()
