"""The rotating lattice against LAMMPS bpm/rotational, in the same run (issue 22, item 3).

The lattice of ``kernel.py`` (400 x 400 = 160,000 particles, 3 bonds a particle), elastic,
with rotation on, one thread, against LAMMPS' bonded-particle model on the same lattice
(``benchmarks/lammps/bpm-rotational.in``: ``bond_style bpm/rotational``, bending and twisting
off, no breaking, no damping; 1 MPI rank, 1 OpenMP thread). The two alternate, round by round;
each round prints both rates (particle-steps per second: LAMMPS' "Loop time" lines, this
kernel's ``Simulation.advance``), and the end gives the medians and their ratio.

LAMMPS is not one of lsmstudy's packages; install it apart (PyPI's ``lammps`` wheel needs
``mpich``'s library beside it):

    python -m venv /tmp/lammps && /tmp/lammps/bin/pip install lammps mpich
    python benchmarks/lammps_bpm.py --lammps-venv /tmp/lammps [--rounds 3] [--beside OTHER]

``--beside OTHER`` times a second checkout's kernel (OTHER, e.g. a ``git worktree`` of an older
commit) in each round too, in a process of its own, right after this one's: before and after a
change against the same LAMMPS rounds, on a machine whose speed drifts from minute to minute.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numba  # noqa: E402
from kernel import make_simulation, measure  # noqa: E402

INPUT = Path(__file__).resolve().parent / "lammps" / "bpm-rotational.in"
LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on 1 procs for (\d+) steps with (\d+) atoms")


def lammps_binary(venv: Path) -> Path:
    found = sorted(venv.glob("lib/python3*/site-packages/lammps/lmp"))
    if not found:
        raise SystemExit(f"no LAMMPS in {venv} (pip install lammps mpich there)")
    return found[0]


def lammps_rates(venv: Path, rows: int, cols: int, steps: int, repeats: int) -> list[float]:
    """Particle-steps per second of each timed ``run`` (the 20-step warm-up left out)."""
    if rows % 2:
        raise SystemExit("rows must be even: LAMMPS' hex cell holds two rows")
    env = {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "LD_LIBRARY_PATH": f"{venv / 'lib'}:{os.environ.get('LD_LIBRARY_PATH', '')}",
    }
    cmd = [str(lammps_binary(venv)), "-in", str(INPUT), "-log", "none"]
    for k, v in (("nx", cols), ("ny", rows // 2), ("steps", steps), ("repeats", repeats)):
        cmd += ["-var", k, str(v)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
    loops = [(float(t), int(s), int(a)) for t, s, a in LOOP.findall(out)]
    if len(loops) != repeats + 1 or loops[-1][2] != rows * cols:
        raise SystemExit(f"unexpected LAMMPS output:\n{out[-2000:]}")
    return [a * s / t for t, s, a in loops[1:]]


BESIDE = """
import sys
sys.path.insert(0, sys.argv[1] + "/benchmarks")
from kernel import make_simulation, measure
sim = make_simulation(int(sys.argv[2]), int(sys.argv[3]), rotation=True)
measure(sim, 20, 1, 1)  # compiled (or loaded) and warm
print("ready", flush=True)
for line in sys.stdin:
    steps, repeats = map(int, line.split())
    print(measure(sim, steps, repeats, 1), flush=True)
"""


def beside(tree: Path, rows: int, cols: int) -> subprocess.Popen:
    """The other checkout's kernel, in a process of its own, waiting for a line per timing."""
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_NUM_THREADS": "2"}
    cmd = [sys.executable, "-c", BESIDE, str(tree), str(rows), str(cols)]
    proc = subprocess.Popen(cmd, cwd=tree, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True)  # fmt: skip
    if proc.stdout.readline().strip() != "ready":
        raise SystemExit(f"the kernel of {tree} did not start")
    return proc


def time_beside(proc: subprocess.Popen, steps: int, repeats: int) -> float:
    proc.stdin.write(f"{steps} {repeats}\n")
    proc.stdin.flush()
    return float(proc.stdout.readline())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lammps-venv", type=Path, required=True, help="a venv with lammps, mpich")
    ap.add_argument("--rows", type=int, default=400)
    ap.add_argument("--cols", type=int, default=400)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--lammps-steps", type=int, default=50, help="steps per LAMMPS timing")
    ap.add_argument("--steps", type=int, default=200, help="steps per lsmstudy timing")
    ap.add_argument("--repeats", type=int, default=3, help="timings per round and program")
    ap.add_argument("--beside", type=Path, help="another checkout, timed in each round too")
    args = ap.parse_args()
    print(f"numba {numba.__version__}; lsmstudy on 1 thread, rotation on; LAMMPS serial")
    ours, theirs, others = [], [], []
    sim = make_simulation(args.rows, args.cols, rotation=True)
    other = beside(args.beside.resolve(), args.rows, args.cols) if args.beside else None
    for r in range(args.rounds):
        lmp = statistics.median(
            lammps_rates(args.lammps_venv, args.rows, args.cols, args.lammps_steps, args.repeats)
        )
        if other and r % 2:  # the two checkouts take turns at going first
            others.append(time_beside(other, args.steps, args.repeats))
        own = measure(sim, args.steps, args.repeats, 1)
        if other and not r % 2:
            others.append(time_beside(other, args.steps, args.repeats))
        theirs.append(lmp)
        ours.append(own)
        line = (
            f"round {r + 1}: LAMMPS bpm/rotational {lmp / 1e6:.3f} M particle-steps/s, "
            f"lsmstudy {own / 1e6:.2f} M: {own / lmp:.1f} x"
        )
        if other:
            line += f"; beside {others[-1] / 1e6:.2f} M: {others[-1] / lmp:.1f} x"
        print(line, flush=True)
    a, b = statistics.median(ours), statistics.median(theirs)
    print(
        f"medians of {args.rounds} rounds ({sim.scene.n_particles} particles, {sim.n_bonds0} "
        f"bonds): lsmstudy {a / 1e6:.2f} M, LAMMPS {b / 1e6:.3f} M: {a / b:.1f} x "
        f"(round by round: {', '.join(f'{o / t:.1f}' for o, t in zip(ours, theirs, strict=True))})"
    )
    if other:
        other.stdin.close()
        other.wait()
        c = statistics.median(others)
        print(
            f"beside ({args.beside}): {c / 1e6:.2f} M, {c / b:.1f} x LAMMPS (round by round: "
            f"{', '.join(f'{o / t:.1f}' for o, t in zip(others, theirs, strict=True))}); "
            f"this checkout over it: {a / c:.3f} (round by round: "
            f"{', '.join(f'{o / q:.3f}' for o, q in zip(ours, others, strict=True))})"
        )


if __name__ == "__main__":
    main()
