"""A narrow lattice against a wide one, one thread (issue 22, item 2: the narrow-lattice path).

Prints, on one thread, the time loop's particle-steps per second of two lattices of the same
160,000 particles and physics (``kernel.py``'s scene: elastic, a piston and a pulse, undamped):
10 columns x 16,000 rows and 400 x 400, rotation off and on, with their ratio (the goal: the
narrow one at half the wide one's rate or more); then the wall time of ``run_case`` on the tiny
case of ``study.py --many`` (0.3 x 0.1 mm at d = 10 um: 10 columns, 448 particles, porosity
0.1, 400 m/s, settled end), median of ``--repeats``. Run it on two trees in alternation to
compare them (``PYTHONPATH=<tree> python benchmarks/narrow.py``).

    python benchmarks/narrow.py [--steps 200] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numba
from kernel import make_simulation, measure

TINY = {
    "sample": {"length": 0.3e-3, "width": 0.1e-3, "particle_diameter": 10e-6},
    "drive": {"kind": "flyer", "thickness": 0.1e-3, "velocity": 400.0},
    "voids": {"porosity": 0.1, "diameter": 30e-6},
    "outputs": {"n_probes": 1},
    "seed": 3,
}


def tiny_case(repeats: int) -> tuple[float, int, int]:
    """(median wall time of run_case, its steps, its particles) on one thread."""
    from lsmstudy.model.case import resolve_case
    from lsmstudy.run.simulate import run_case

    resolved = resolve_case(TINY)
    run_case(resolved, threads=1)  # compiled by then
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = run_case(resolved, threads=1)
        times.append(time.perf_counter() - t0)
    data = out["data"]
    steps = round(float(out["attrs"]["end_time"]) / float(out["attrs"]["used.numerics.time_step"]))
    n = round(float(data["particle_steps_per_second"]) * float(data["loop_time"]) / steps)
    return statistics.median(times), steps, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"numba {numba.__version__}; one thread")
    for rotation in (False, True):
        rates = {}
        for rows, cols in ((16000, 10), (400, 400)):
            sim = make_simulation(rows, cols, rotation)
            rates[cols] = measure(sim, args.steps, args.repeats, 1)
        print(
            f"rotation {'on ' if rotation else 'off'}: 10 columns {rates[10] / 1e6:.1f} M "
            f"particle-steps/s, 400 columns {rates[400] / 1e6:.1f} M: "
            f"{rates[10] / rates[400]:.2f} of the wide rate",
            flush=True,
        )
    wall, steps, n = tiny_case(args.repeats)
    print(
        f"tiny case: {wall:.3f} s for {steps} steps of {n} particles "
        f"({wall / steps * 1e6:.0f} us a step)"
    )


if __name__ == "__main__":
    main()
