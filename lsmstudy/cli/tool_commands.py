"""The commands around a study: one case, the speed-accuracy trade, calibration, the
adaptive search, and the kernel cache."""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
from pathlib import Path
from typing import Annotated

import typer

from lsmstudy.cli.common import (
    EXIT_CODES,
    MAX_CORE_HOURS,
    MaxCoreHours,
    _check_options,
    _echo_summary,
    _fail,
    _hours,
    _load_with_estimate,
    _os_error,
    _progress_printer,
    _read_toml,
    _refuse_foreign,
    _scheduler_unreachable,
    _seconds,
    app,
)


@app.command(
    "case", epilog="\b\nExample:\n  lsmstudy case studies/demo-case.toml -o results/demo.nc"
)
def case_command(
    case_file: Annotated[Path, typer.Argument(help="TOML file with one case's sections")],
    output: Annotated[
        Path | None,
        typer.Option("--output", "-o", help="netCDF file (default: results/<stem>.nc beside it)"),
    ] = None,
    threads: Annotated[int, typer.Option(min=0, help="numba threads (0: all cores)")] = 0,
) -> None:
    """Run one case (no sweep) and write its dataset."""
    _check_options(None, threads)
    from lsmstudy.model.case import CaseError

    case = _read_toml(case_file)
    case.pop("study", None)
    if "sweep" in case:
        _fail(f"{case_file}: has a [sweep]; run a study with 'lsmstudy run'")
    from lsmstudy.model.materials import MaterialError
    from lsmstudy.run.simulate import simulate
    from lsmstudy.run.validity import ModelValidityError

    # like a study's, the default is beside the file, whatever the current folder
    output = output or case_file.parent / "results" / f"{case_file.stem}.nc"
    bar = _progress_printer()
    try:
        from lsmstudy.model.case import resolve_case
        from lsmstudy.model.scene import flyer_note

        note = flyer_note(resolve_case(case))
        _check_writable(output)  # after the case's keys are checked, before the run
        if note:
            typer.echo(f"note: {note}", err=True)
        ds = simulate(case, threads=threads or None, progress=bar)
        bar(1.0)  # the bar's fraction is of the latest end (max_end_time): a run settles sooner
    except CaseError as exc:
        _fail(f"{case_file}: {exc}")
    except MaterialError as exc:
        _fail(f"{case_file}: material: {exc}")
    except ModelValidityError as exc:
        _fail(f"{case_file}: the case is outside what the model can represent: {exc}", 3)
    finally:
        if sys.stderr.isatty():
            sys.stderr.write("\n")
    from lsmstudy.run.dataset import write_netcdf

    try:
        write_netcdf(ds, output)
    except OSError as exc:
        _os_error(exc, f"cannot write {output}")
    typer.echo(
        f"{int(ds.n_particles)} particles, {int(ds.n_steps)} steps in {float(ds.wall_time):.2f} s "
        f"({float(ds.particle_steps_per_second) / 1e6:.1f} M particle-steps/s); "
        f"max energy error {float(ds.max_energy_error):.2e}"
    )
    typer.echo(f"peak free-surface velocity {float(ds.free_surface_velocity.max()):.2f} m/s")
    typer.echo(f"wrote {output}")


def _check_writable(output: Path) -> None:
    """Refuse (exit 6) an output file that cannot be written: a folder, a folder that cannot
    be made or written into (a file made there and removed at once)."""
    import tempfile

    if output.is_dir():
        _fail(f"cannot write {output}: is a folder; give the netCDF file's name", 6)
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(
            dir=output.parent, prefix=f".{output.name}.", suffix=".probe"
        ):
            pass
    except OSError as exc:
        _os_error(exc, f"cannot write {output}")


@app.command(
    "converge",
    epilog="\b\nExamples:\n  lsmstudy converge studies/accuracy/dense-300.toml --plan\n"
    "  lsmstudy converge studies/accuracy/*.toml --workers 2\n"
    "  lsmstudy converge studies/accuracy/porous-600.toml --report-only\n\n" + EXIT_CODES,
)
def converge_command(
    files: Annotated[list[Path], typer.Argument(help="convergence files (TOML with [converge])")],
    plan_only: Annotated[
        bool, typer.Option("--plan", help="list the levers' cases and their cost; run nothing")
    ] = False,
    report_only: Annotated[
        bool, typer.Option("--report-only", help="the report from the finished cases alone")
    ] = False,
    workers: Annotated[
        int, typer.Option(min=0, help="local worker processes (0: one per core)")
    ] = 0,
    threads: Annotated[
        int, typer.Option(min=0, help="numba threads per case (0: the cores left per worker)")
    ] = 0,
    output: Annotated[
        Path | None,
        typer.Option("--output", "-o", help="report folder (default: <results>/converge)"),
    ] = None,
) -> None:
    """Measure the speed-accuracy trade of a base scene: run each lever's cases (resumable,
    on the platform of 'run'), then the table, plots and recommendation (issue 9).

    A case that fails (the energy guard at a large time step) is part of the measurement: it
    is shown as failed in the table and the exit code stays 0 once the report is written."""
    from lsmstudy.analysis.converge import costs_of, load_plan, report, run_plan
    from lsmstudy.study.provenance import case_states
    from lsmstudy.study.runner import StudyBusy
    from lsmstudy.study.spec import StudyError, plural

    _check_options(None, threads)
    failed_any = False
    for path in files:
        try:
            plan = load_plan(path)
            costs = costs_of(plan)
        except StudyError as exc:  # ConvergeError, and a file that cannot be read
            _fail(str(exc))
        study = plan.study
        if plan_only:
            states = case_states(study)
            groups = {}
            for r in plan.runs:
                groups.setdefault(r.group, []).append(r)
            for g, runs in groups.items():
                est = sum(costs[r.case_id] for r in runs)
                levels = "; ".join(
                    ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in r.level)
                    for r in runs
                )
                typer.echo(f"{g}: {len(runs)} runs ({levels}); about {_seconds(est)} of one core")
            left = [c for c in study.cases if states[c.id] != "done"]
            total = sum(costs[c.id] for c in left)
            typer.echo(
                f"{path}: {plural(len(study.cases), 'case')}, {len(left)} to run, about "
                f"{_seconds(total)} of one core; results in {study.cases_dir}"
            )
            continue
        if not report_only:
            _refuse_foreign(path, study)
            try:
                summary = run_plan(
                    plan, workers=workers or None, threads=threads or None, echo=typer.echo
                )
            except StudyBusy as exc:
                _fail(f"{path}: {exc}", 4)
            except OSError as exc:
                _os_error(exc, f"{path}: cannot write the results in {study.output}")
            _echo_summary(study, summary)
            failed_any |= bool(summary.failed)
            if summary.interrupted:
                typer.echo("interrupted: finished cases are kept; run again to resume")
                raise typer.Exit(130)
        try:
            report(plan, output if len(files) == 1 else None, echo=typer.echo)
        except OSError as exc:
            _os_error(exc, f"{path}: cannot write the report")
    if failed_any:
        # a level past what the model takes (C near the limit trips the energy guard) is a
        # measurement: it is in the table, and the report was written
        typer.echo("some cases failed: they are in the table as failed (with the reason)")


@app.command(
    "calibrate",
    epilog="\b\nExamples:\n  lsmstudy calibrate studies/materials/alumina.toml\n"
    "  lsmstudy calibrate studies/materials/alumina.toml --workers 2\n\n" + EXIT_CODES,
)
def calibrate_command(
    file: Annotated[Path, typer.Argument(help="material file (TOML with [material], [calibrate])")],
    workers: Annotated[
        int, typer.Option(min=0, help="local worker processes (0: one per core)")
    ] = 0,
    check: Annotated[
        list[float] | None,
        typer.Option(
            "--check-diameter",
            help="after the fit, rerun its virtual experiments at this particle diameter (m); "
            "repeatable",
        ),
    ] = None,
    plan_only: Annotated[
        bool, typer.Option("--plan", help="the stages' cases and their cost; run nothing")
    ] = False,
) -> None:
    """Fit the lattice's two failure energies to a material's elastic limit and spall strength
    by virtual experiments at its reference diameter (a plate-impact ladder, a spall test, a
    time of flight), then write the calibrated preset, the table (lattice against target
    against source) and the fit's plot. Resumable: the cases run on the platform of 'run'."""
    from lsmstudy.analysis.calibrate import (
        CalibrateError,
        _study,
        calibrate,
        check_diameters,
        estimate,
        load,
        report,
    )
    from lsmstudy.study.runner import StudyBusy

    plan, est = _load_with_estimate(load, estimate, file)
    stages = ", ".join(f"{s} {n} ({_seconds(c)})" for s, (n, c) in est["stages"].items())
    typer.echo(
        f"{file}: first round {est['cases']} cases, about {_seconds(est['first_round'])} of one "
        f"core ({stages}); at most {est['most_cases']} cases, about {_seconds(est['most'])}, "
        f"if every round runs; results in {plan.output / 'cases'}"
    )
    if plan_only:
        return
    _refuse_foreign(file, _study(plan, []))
    try:
        result = calibrate(plan, workers=workers or None, echo=typer.echo)
        if check:
            check_diameters(plan, result, check, workers=workers or None, echo=typer.echo)
        report(plan, result, echo=typer.echo)
    except CalibrateError as exc:
        _fail(str(exc), 1)
    except StudyBusy as exc:
        _fail(f"{file}: {exc}", 4)
    except KeyboardInterrupt:
        typer.echo("interrupted: finished cases are kept; run again to resume")
        raise typer.Exit(130) from None
    except OSError as exc:
        _os_error(exc, f"{file}: cannot write the results in {plan.output}")
    if not result["converged"]:
        typer.echo("not within the tolerance: the preset is the best round's (see the table)")
        raise typer.Exit(1)


@app.command(
    "explore",
    epilog="\b\nExamples:\n  lsmstudy explore studies/paper/shielding-explore.toml --workers 2\n"
    "  lsmstudy explore big.toml --scheduler tcp://10.0.0.5:8786\n\n" + EXIT_CODES,
)
def explore_command(
    file: Annotated[Path, typer.Argument(help="explore file (a study file with [explore])")],
    workers: Annotated[
        int, typer.Option(min=0, help="local worker processes (0: one per core)")
    ] = 0,
    scheduler: Annotated[
        str | None, typer.Option(help="address of an existing dask scheduler")
    ] = None,
    plan_only: Annotated[
        bool, typer.Option("--plan", help="the grid, the budget and their cost; run nothing")
    ] = False,
    max_core_hours: MaxCoreHours = None,
) -> None:
    """Search where a quantity crosses a level (or peaks) over one to three continuous keys,
    adaptively: more seeds and more points only where the answer is uncertain (issue 20).
    Every point is a case of the platform (resumable, cached); writes explore.nc, explore.md
    and map.png under <output>/explore."""
    from lsmstudy.analysis.explore import report
    from lsmstudy.study.explore import _study, estimate, explore, load, progress_line
    from lsmstudy.study.runner import SchedulerUnreachable, StudyBusy

    _check_options(scheduler)
    plan, est = _load_with_estimate(load, estimate, file)
    n = workers or (os.cpu_count() or 1)
    low, mean, high = est["per_case"]
    typer.echo(
        f"{file}: {est['points']} grid points; at most {est['most']} cases, about "
        f"{_seconds(est['core_s'])} of one core ({_seconds(low)} to {_seconds(high)} a case); "
        f"rounds of {2 * n} cases; results in {plan.output / 'cases'}"
    )
    limit = MAX_CORE_HOURS if max_core_hours is None else max_core_hours
    if est["core_s"] / 3600 > limit:
        _fail(
            f"{file}: the search is estimated at {_hours(est['core_s'] / 3600)} core-hours, more "
            f"than the limit of {_hours(limit)} (--max-core-hours raises it; explore.budget or "
            "explore.core_hours bounds it)"
        )
    if plan_only:
        return
    _refuse_foreign(file, _study(plan, [])[0])
    typer.echo(f"{file}: exploring {', '.join(plan.spec.keys)} in batches of {2 * n} cases")
    try:
        sp = explore(plan, workers=workers or None, scheduler=scheduler, echo=typer.echo)
    except StudyBusy as exc:
        _fail(f"{file}: {exc}", 4)
    except SchedulerUnreachable as exc:
        _scheduler_unreachable(exc)
    except KeyboardInterrupt:
        typer.echo("interrupted: finished cases are kept; run again to resume")
        raise typer.Exit(130) from None
    except OSError as exc:
        _os_error(exc, f"{file}: cannot write the results in {plan.output}")
    typer.echo(f"estimate: {progress_line(sp)}")
    try:
        report(plan, sp, echo=typer.echo)
    except OSError as exc:
        _os_error(exc, f"{file}: cannot write the report")


def _folder_size(folder: Path) -> int:
    total = 0
    for p in folder.rglob("*"):
        with contextlib.suppress(OSError):
            if p.is_file() and not p.is_symlink():
                total += p.stat().st_size
    return total


@app.command(
    "cache",
    epilog="\b\nExamples:\n  lsmstudy cache\n  lsmstudy cache --clear",
)
def cache_command(
    clear: Annotated[
        bool, typer.Option("--clear", help="delete every compiled kernel (recompiled on next use)")
    ] = False,
) -> None:
    """The compiled kernels' cache: its folder, its size and the variants compiled into it;
    --clear empties it (and the folders of other versions, and any set aside as poisoned)."""
    from lsmstudy.kernels.cache import cache_dir, enabled

    theirs = os.environ.get("NUMBA_CACHE_DIR")
    if theirs:  # numba's own folder, as the user set it (kernels.jit): not lsmstudy's to manage
        if clear:
            _fail(f"NUMBA_CACHE_DIR={theirs} is numba's own cache: delete it yourself, or unset it")
        typer.echo(f"kernel cache: NUMBA_CACHE_DIR={theirs} (numba's own layout; unset it for")
        typer.echo("  lsmstudy's folder, its check and --clear)")
        return
    folder = cache_dir()
    root = folder.parent
    others = sorted(p for p in root.iterdir() if p != folder) if root.is_dir() else []
    if clear:
        removed = [p for p in [folder, *others] if p.exists()]
        try:
            for p in removed:
                shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
        except OSError as exc:
            _os_error(exc, f"cannot delete the kernel cache in {root}")
        typer.echo(
            f"deleted {len(removed)} folder(s) under {root}; the kernels compile on next use"
        )
        return
    state = "on" if enabled() else "off (LSMSTUDY_NUMBA_CACHE=0)"
    typer.echo(f"kernel cache ({state}): {folder}")
    if folder.is_dir():
        warm = sorted(m.name.rsplit("-", 1)[-1] for m in folder.glob(".warm*-r?d?"))
        names = {"r1d1": "rotation, damped", "r1d0": "rotation, undamped",
                 "r0d1": "no rotation, damped", "r0d0": "no rotation, undamped"}  # fmt: skip
        typer.echo(f"  {_folder_size(folder) / 2**20:.1f} MiB, {len(list(folder.rglob('*.nbc')))} "
                   "compiled entries")  # fmt: skip
        shown = "; ".join(names.get(w, w) for w in warm) or "none yet"
        typer.echo(f"  variants compiled: {shown}")
    else:
        typer.echo("  empty: the kernels compile on first use (about a minute per variant)")
    for p in others:
        kind = "set aside as poisoned" if ".poisoned-" in p.name else "another version's"
        typer.echo(f"  {kind}: {p.name}, {_folder_size(p) / 2**20:.1f} MiB (--clear deletes it)")
