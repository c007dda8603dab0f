"""Platform speed: a study of small cases on 1 and on 2 local workers, and the overhead per case.

The study is ``--cases`` seeds of a porous flyer impact (1 mm x 0.2 mm at d = 10 um, about
3,000 particles and 3,000 steps, near 1 s each). Each repeat runs it with 1 worker and with 2
(``--force``, in alternating order), in this one process, and prints the study's wall time and
the platform's overhead per case: the time loop's wall time times the workers, less the sum of
the cases' own wall times (``simulate`` from resolving the case to its dataset), divided by the
cases. That is submission, transfer of the dataset back, netCDF writing and progress; the
cluster's start (printed apart) is once per study.

    python benchmarks/study.py [--cases 8] [--repeats 3] [--threads 1]

With ``--threads 1`` (the default here) every case runs on one core, so the ratio measures what
the second worker adds; with ``--threads 0`` a lone worker's cases use both cores (lsmstudy's
default when there are fewer workers than cores).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

STUDY = """
[study]
name = "bench"
output = "{out}"
[sample]
length = 1e-3
width = 0.2e-3
particle_diameter = 10e-6
[drive]
kind = "flyer"
thickness = 0.5e-3
velocity = 400.0
[voids]
porosity = 0.1
diameter = 50e-6
[outputs]
n_probes = 3
[sweep]
seed = {{count = {cases}}}
"""


def main() -> None:
    from lsmstudy.runner import run_study
    from lsmstudy.study import load_study

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--threads", type=int, default=1, help="numba threads per case (0: lsmstudy's default)"
    )
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(STUDY.format(out=Path(tmp) / "out", cases=args.cases))
        study = load_study(path)
        walls = {1: [], 2: []}
        over = {1: [], 2: []}
        for r in range(args.repeats):
            for workers in (1, 2) if r % 2 == 0 else (2, 1):
                s = run_study(
                    study,
                    workers=workers,
                    force=True,
                    threads=args.threads or None,
                    echo=lambda *_: None,
                )
                t = s.timings
                overhead = (t["loop"] * workers - sum(t["case_wall"])) / args.cases
                walls[workers].append(s.wall_time)
                over[workers].append(overhead)
                print(
                    f"repeat {r + 1}, {workers} worker(s): study {s.wall_time:.2f} s (start "
                    f"{t['startup']:.2f} s, loop {t['loop']:.2f} s, cases "
                    f"{sum(t['case_wall']):.2f} s, writing {t['write']:.2f} s); overhead "
                    f"{overhead:.3f} s per case",
                    flush=True,
                )
        m1, m2 = statistics.median(walls[1]), statistics.median(walls[2])
        print(
            f"median: 1 worker {m1:.2f} s, 2 workers {m2:.2f} s, ratio {m2 / m1:.2f}; overhead "
            f"per case {statistics.median(over[1]):.3f} s (1 worker), "
            f"{statistics.median(over[2]):.3f} s (2 workers)"
        )


if __name__ == "__main__":
    main()
