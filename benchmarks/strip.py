"""The narrowest periodic strip (issue 22, item 6): one dense case at its full width and on its
strip, in the same process, alternated; wall time of ``lsmstudy.simulate``, medians.

    python benchmarks/strip.py [--repeat 3] [--threads 1]

The case: a dense alumina target 1 mm x 0.2 mm, d = 10 um (20 columns: a strip of 4), a flyer
of the target's own material 0.3 mm thick at 600 m/s (a crushed face), auto end. Before timing,
one run compiles (or loads) the kernels. Prints each run, the medians, their ratio, and the
largest difference of the free-surface record and of the damage fraction between the two.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import numpy as np

import lsmstudy

CASE = {
    "sample": {"length": 1e-3, "width": 0.2e-3, "particle_diameter": 10e-6},
    "drive": {"kind": "flyer", "thickness": 0.3e-3, "velocity": 600.0},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    full_case = copy.deepcopy(CASE)
    full_case["numerics"] = {"strip": "off"}
    lsmstudy.simulate(CASE, threads=args.threads)  # compile or load the kernels
    times = {"full": [], "strip": []}
    last = {}
    for _ in range(args.repeat):
        for name, case in (("full", full_case), ("strip", CASE)):
            t0 = time.perf_counter()
            ds = lsmstudy.simulate(case, threads=args.threads)
            times[name].append(time.perf_counter() - t0)
            last[name] = ds
            print(f"{name}: {times[name][-1]:.2f} s", flush=True)
    med = {k: statistics.median(v) for k, v in times.items()}
    s, f = last["strip"], last["full"]
    fsv = float(np.max(np.abs(s.free_surface_velocity.values - f.free_surface_velocity.values)))
    dmg = abs(float(s.damage_fraction[-1]) - float(f.damage_fraction[-1]))
    print(
        f"particles {int(f.n_particles)} (strip: {s.attrs['used.numerics.strip_columns']} of "
        f"20 columns), steps {int(f.n_steps)}, damage {float(f.damage_fraction[-1]):.4f}"
    )
    print(
        f"median full {med['full']:.2f} s, strip {med['strip']:.2f} s, "
        f"full / strip {med['full'] / med['strip']:.2f}"
    )
    print(f"largest difference: free-surface velocity {fsv:.3g} m/s, damage fraction {dmg:.3g}")


if __name__ == "__main__":
    main()
