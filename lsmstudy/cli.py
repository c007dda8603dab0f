"""The command line, thin: each command parses, calls the library and prints.

Nothing heavy (numba, xarray, dask, matplotlib) is imported at start, so ``--help`` is fast.
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path
from typing import Annotated

import typer

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="lsmstudy: lattice-spring parameter studies of shock fracture in porous ceramics.",
)


@app.callback()
def _root() -> None:
    """lsmstudy: lattice-spring parameter studies of shock fracture in porous ceramics."""


def _fail(message: str, code: int = 2) -> None:
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code)


def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        _fail(f"{path}: no such file")
    except tomllib.TOMLDecodeError as exc:
        _fail(f"{path}: not valid TOML: {exc}")


@app.command("case")
def case_command(
    case_file: Annotated[Path, typer.Argument(help="TOML file with one case's sections")],
    output: Annotated[Path | None, typer.Option("--output", "-o", help="netCDF file")] = None,
    threads: Annotated[int, typer.Option(help="numba threads (0: all cores)")] = 0,
) -> None:
    """Run one case (no sweep) and write its dataset."""
    from .case import CaseError

    case = _read_toml(case_file)
    case.pop("study", None)
    if "sweep" in case:
        _fail(f"{case_file}: has a [sweep]; run a study with 'lsmstudy run'")
    from .simulation import ModelValidityError, simulate

    output = output or Path("results") / f"{case_file.stem}.nc"
    bar = _progress_printer()
    try:
        ds = simulate(case, threads=threads or None, progress=bar)
    except CaseError as exc:
        _fail(f"{case_file}: {exc}")
    except ModelValidityError as exc:
        _fail(f"{case_file}: the case is outside what the model can represent: {exc}", 3)
    finally:
        if sys.stderr.isatty():
            sys.stderr.write("\n")
    from .dataset import write_netcdf

    write_netcdf(ds, output)
    typer.echo(
        f"{int(ds.n_particles)} particles, {int(ds.n_steps)} steps in {float(ds.wall_time):.2f} s "
        f"({float(ds.particle_steps_per_second) / 1e6:.1f} M particle-steps/s); "
        f"max energy error {float(ds.max_energy_error):.2e}"
    )
    typer.echo(f"peak free-surface velocity {float(ds.free_surface_velocity.max()):.2f} m/s")
    typer.echo(f"wrote {output}")


def _load(study_file: Path, check: bool = True):
    """The study, checked (every case resolved and, with ``check``, buildable)."""
    from .case import CaseError
    from .study import StudyError, load_study, swept_label

    try:
        study = load_study(study_file)
        sizes = {}
        if check:
            from .scene import describe

            for c in study.cases:
                try:
                    sizes[c.id] = describe(c.case)
                except CaseError as exc:
                    at = swept_label(c.swept)
                    raise StudyError(
                        study_file, exc.key, f"{exc.message} (in the case {at})"
                    ) from None
    except StudyError as exc:
        _fail(str(exc))
    return study, sizes


# the cost estimate of `plan`: site-steps per second of one core with rotation, fracture and
# contacts on. benchmarks/README.md: 16 M for the 160,000-site lattice with rotation, 1.12x that
# with fracture and contacts; a small case (3,300 sites, 400 output samples) runs at about 6 M
# in its time loop, the outputs weighing more. 8 M is between the two.
PLAN_RATE = 8e6


@app.command("plan")
def plan_command(
    study_file: Annotated[Path, typer.Argument(help="study file (TOML)")],
) -> None:
    """List a study's cases, their size and estimated cost, without running anything."""
    study, sizes = _load(study_file)
    keys = study.swept_keys
    from .runner import case_states

    states = case_states(study)
    head = ["case", *keys, "particles", "steps", "est. core-s", "state"]
    rows = []
    total = 0.0
    for c in study.cases:
        sz = sizes[c.id]
        cost = sz["n_sites"] * sz["n_steps"] / PLAN_RATE
        total += cost if states[c.id] != "done" else 0.0
        rows.append(
            [c.id, *[f"{c.swept[k]:g}" if isinstance(c.swept[k], float) else str(c.swept[k])
                     for k in keys],
             str(sz["n_particles"]), str(sz["n_steps"]), f"{cost:.1f}", states[c.id]]
        )  # fmt: skip
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    typer.echo("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)))
    for r in rows:
        typer.echo("  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)))
    import os

    cores = os.cpu_count() or 1
    typer.echo(
        f"{len(study.cases)} cases; still to run: about {total:.0f} core-seconds "
        f"(~{total / cores:.0f} s on {cores} cores, at {PLAN_RATE / 1e6:.0f} M particle-steps/s "
        "per core, plus about 0.3 s per case, 1 s per worker and 1 s to start the cluster)"
    )
    typer.echo(f"results go to {study.cases_dir}/ and {study.output / 'study.nc'}")


@app.command("run")
def run_command(
    study_file: Annotated[Path, typer.Argument(help="study file (TOML)")],
    workers: Annotated[
        int, typer.Option(help="local worker processes (0: one per core, at most one per case)")
    ] = 0,
    scheduler: Annotated[
        str | None, typer.Option(help="address of a running dask scheduler, tcp://HOST:PORT")
    ] = None,
    force: Annotated[bool, typer.Option(help="rerun cases that are already done")] = False,
    fail_fast: Annotated[bool, typer.Option(help="stop at the first failed case")] = False,
    threads: Annotated[
        int, typer.Option(help="numba threads per case (0: the cores left per worker)")
    ] = 0,
) -> None:
    """Run a study's cases (what is not done yet) and write study.nc."""
    from .runner import StudyBusy, run_study

    study, _ = _load(study_file)
    try:
        summary = run_study(
            study,
            workers=workers or None,
            scheduler=scheduler,
            force=force,
            fail_fast=fail_fast,
            threads=threads or None,
            echo=typer.echo,
        )
    except StudyBusy as exc:
        _fail(f"{study_file}: {exc}", 4)
    from .runner import failure_line
    from .study import plural

    typer.echo(
        f"{plural(len(summary.done), 'case')} done, {len(summary.failed)} failed, "
        f"{len(summary.skipped)} already done; {summary.wall_time:.1f} s"
    )
    for cid in summary.failed:
        status, first = failure_line(study, cid)
        typer.echo(f"  failed {cid} ({status}): {first}")
    if summary.failed:
        typer.echo(f"  (tracebacks in {study.cases_dir}/<id>.failed.json)")
    if summary.combined:
        typer.echo(f"wrote {summary.combined}")
    if summary.interrupted:
        typer.echo("interrupted: finished cases are kept; run again to resume")
        raise typer.Exit(130)
    if summary.failed:
        raise typer.Exit(1)


@app.command("status")
def status_command(
    study_file: Annotated[Path, typer.Argument(help="study file (TOML)")],
) -> None:
    """Report done, failed and missing cases, from the result files alone."""
    from .runner import case_states, failure_line
    from .study import swept_label

    study, _ = _load(study_file, check=False)
    states = case_states(study)
    counts = {k: sum(1 for v in states.values() if v == k) for k in ("done", "failed", "missing")}
    typer.echo(
        f"{study.name}: {len(states)} cases: {counts['done']} done, {counts['failed']} failed, "
        f"{counts['missing']} missing ({study.cases_dir})"
    )
    for c in study.cases:
        if states[c.id] == "failed":
            status, first = failure_line(study, c.id)
            typer.echo(f"  failed {c.id} [{swept_label(c.swept)}] ({status}): {first}")
    missing = [c for c in study.cases if states[c.id] == "missing"]
    for c in missing[:20]:
        typer.echo(f"  missing {c.id} [{swept_label(c.swept)}]")
    if len(missing) > 20:
        typer.echo(f"  ... and {len(missing) - 20} more missing")


@app.command("report")
def report_command(
    study: Annotated[Path, typer.Argument(help="study file (TOML) or its study.nc")],
    case: Annotated[
        str | None, typer.Option(help="case id (or a prefix) of the damage map")
    ] = None,
) -> None:
    """Draw a study's summary plots (PNG) next to its results and print their paths."""
    from .combine import study_file_of
    from .study import StudyError

    try:
        nc = study_file_of(study)
    except StudyError as exc:
        _fail(str(exc))
    if not nc.exists():
        _fail(f"{nc}: no such file; run the study first ('lsmstudy run')")
    from .report import make_report

    try:
        paths = make_report(nc, case=case)
    except ValueError as exc:
        _fail(str(exc))
    for p in paths:
        typer.echo(f"wrote {p}")


def _progress_printer():
    """A bar on a terminal (redrawn per percent); every 25 % elsewhere (logs stay short)."""
    tty = sys.stderr.isatty()
    last = [-1]

    def show(fraction: float) -> None:
        step = int(100 * fraction) if tty else 25 * int(4 * fraction)
        if step == last[0]:
            return
        last[0] = step
        n = int(40 * fraction)
        end = "" if tty else "\n"
        sys.stderr.write(f"\r[{'#' * n}{'.' * (40 - n)}] {100 * fraction:5.1f} %{end}")
        sys.stderr.flush()

    return show


def main() -> None:  # pragma: no cover
    app()
