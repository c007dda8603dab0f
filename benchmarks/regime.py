"""Speed in the paper's regime: a porous alumina sample that fractures heavily, on 1 and 2 threads.

The scene of issue 13: alumina, L 2 mm, W 1 mm, d 10 um, a 0.5 mm flyer at 500 m/s, porosity
0.1 with 50 um voids, seed 1 (26,670 particles), run for ``--end-time`` (400 ns: 4,163 steps,
by which 60 % of the target's bonds are broken; the share is printed). Each run is a whole case
(``run_case``: the compiled loop, the output samples and the end-state checks, not the set-up);
it prints the medians over ``--repeats`` of

- ``loop``: particle-steps per second of the compiled loop alone (the dataset's
  ``particle_steps_per_second``);
- ``wall``: particle-steps per second of the whole run, samples and checks included;
- ``samples``: the share of the run's wall time spent taking the output samples (with their
  validity checks), and the share spent outside the compiled loop in all (samples, the
  end-state checks every quarter window, the set-up of the forces and the end state);

for the scene as it is, for the same scene with ``criterion = "none"`` (the elastic reference of
the target "at least 0.75 of the elastic throughput") and, with ``--few-samples``, with 20
output samples in place of the default interval. ``--profile`` times each part of one step at
the end state, on 1 and 2 threads.

    python benchmarks/regime.py [--repeats 3] [--end-time 400e-9] [--profile] [--few-samples]
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import time

import numba
import numpy as np

from lsmstudy.kernels.jit import call_literal
from lsmstudy.model.case import resolve_case
from lsmstudy.model.scene import build_scene
from lsmstudy.run.simulate import warm_up
from lsmstudy.run.simulation import LITERAL, Simulation

# the thread count asked for, held (run.threads.Governor would move it on a loaded machine)
os.environ.setdefault("LSMSTUDY_GOVERNOR", "0")


def case(criterion: str = "griffith", end_time: float = 400e-9, interval=None) -> dict:
    out = {
        "material": {"preset": "alumina"},
        "sample": {"length": 2e-3, "width": 1e-3, "particle_diameter": 10e-6},
        "drive": {"kind": "flyer", "thickness": 0.5e-3, "velocity": 500.0},
        "voids": {"porosity": 0.1, "diameter": 50e-6},
        "fracture": {"criterion": criterion},
        "numerics": {"end_time": end_time},
        "seed": 1,
    }
    if interval is not None:
        out["outputs"] = {"output_interval": interval}
    return out


def run_once(c: dict, threads: int) -> dict:
    scene = build_scene(resolve_case(c))
    sim = Simulation(scene, threads=threads)
    spent = [0.0]
    sample = sim._sample

    def timed_sample(*args):
        t = time.perf_counter()
        sample(*args)
        spent[0] += time.perf_counter() - t

    sim._sample = timed_sample
    t0 = time.perf_counter()
    out = sim.run()
    wall = time.perf_counter() - t0
    d = out["data"]
    ps = d["n_particles"] * d["n_steps"]
    return {
        "loop": d["particle_steps_per_second"],
        "wall": ps / wall,
        "outside": 1.0 - d["loop_time"] / wall,
        "samples": spent[0] / wall,
        "broken": float(d["damage_fraction"][-1]),
        "n_steps": int(d["n_steps"]),
        "n_particles": int(d["n_particles"]),
        "n_samples": int(d["free_surface_velocity"].size),
        "rebuilds": int(d["n_contact_rebuilds"]),
        "sim": sim,
    }


def medians(runs: list[dict]) -> dict:
    keys = ("loop", "wall", "outside", "samples")
    out = {k: statistics.median(r[k] for r in runs) for k in keys}
    out.update({k: runs[0][k] for k in runs[0] if k not in keys})
    return out


def report(label: str, m: dict) -> None:
    print(
        f"  {label:<34s} loop {m['loop'] / 1e6:6.1f} M/s  wall {m['wall'] / 1e6:6.1f} M/s  "
        f"samples {100 * m['samples']:4.1f} %, all outside the loop {100 * m['outside']:4.1f} %  "
        f"({m['n_samples']} samples, "
        f"{m['n_steps']} steps, {m['broken'] * 100:.0f} % broken, {m['rebuilds']} rebuilds)"
    )


def profile(sim: Simulation, threads: int, steps: int = 50) -> None:
    """Seconds per step of each part of the step, at the state ``sim`` is in."""
    from lsmstudy.kernels import bonds, contacts, integrate

    numba.set_num_threads(threads)
    sim = copy.deepcopy(sim)
    par, s, con, k, books = sim.particles, sim.slots, sim.contacts, sim.constants, sim.books
    rot = sim.scene.rotation
    cap = contacts.friction_cap(k.mass, k.dt)

    def timed(f):
        f()
        t0 = time.perf_counter()
        for _ in range(steps):
            f()
        return (time.perf_counter() - t0) / steps

    save = np.array(s.state)

    def bond_pass():
        s.state[:] = save  # the same bonds break in every timed call
        call_literal(
            bonds.accumulate_bond_forces,
            LITERAL,
            slots=s,
            particles=par,
            consts=k,
            books=books,
            rotation=rot,
            fracture=True,
            energy=False,
            damping=sim.damping,
        )

    sim.advance(1)
    while not integrate.rebuild_pairs(con, par, s, k):  # room for the timed rebuilds
        sim._grow_pairs()
        con = sim.contacts
    parts = {
        "whole step": lambda: sim.advance(1),
        "bond forces + fracture": bond_pass,
        "contact forces": lambda: contacts.accumulate_contact_forces(con, par, k, cap, rot),
        "friction power": lambda: contacts.friction_power(con, par, k, rot),
        "pair-list rebuild": lambda: integrate.rebuild_pairs(con, par, s, k),
        "skin test": lambda: contacts.skin_exceeded(
            con.cand, con.counts[0], par.x, par.y, con.ref_x, con.ref_y, 0.5 * k.skin
        ),
    }
    out = {name: timed(f) for name, f in parts.items()}
    print(
        f"  {threads} thread(s), {int(con.counts[0])} candidates, {int(con.counts[1])} pairs: "
        + ", ".join(f"{name} {1e3 * t:.3f} ms" for name, t in out.items())
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--end-time", type=float, default=400e-9)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--few-samples", action="store_true")
    ap.add_argument("--threads", type=int, nargs="*", default=[1, 2])
    args = ap.parse_args()
    warm_up()
    print(f"numba {numba.__version__}, {numba.config.NUMBA_NUM_THREADS} threads available")
    kinds = [("as is (griffith)", case("griffith", args.end_time))]
    kinds.append(("criterion none (elastic reference)", case("none", args.end_time)))
    if args.few_samples:
        few = case("griffith", args.end_time, args.end_time / 20)
        kinds.append(("as is, 20 output samples", few))
    results: dict = {}
    for threads in args.threads:
        print(f"{threads} thread(s):")
        for label, c in kinds:
            m = medians([run_once(c, threads) for _ in range(args.repeats)])
            results[(threads, label)] = m
            report(label, m)
        fr = results[(threads, kinds[0][0])]["loop"]
        el = results[(threads, kinds[1][0])]["loop"]
        print(f"  fractured / elastic (loop): {fr / el:.2f}")
    if len(args.threads) > 1:
        t1, t2 = args.threads[0], args.threads[-1]
        for label, _ in kinds:
            a, b = results[(t1, label)], results[(t2, label)]
            print(
                f"{t2} / {t1} threads, {label}: loop {b['loop'] / a['loop']:.2f}x, "
                f"wall {b['wall'] / a['wall']:.2f}x"
            )
    if args.profile:
        sim = results[(args.threads[0], kinds[0][0])]["sim"]
        print("one step's parts at the end state:")
        for threads in args.threads:
            profile(sim, threads)


if __name__ == "__main__":
    main()
