"""The command line, thin: each command parses, calls the library and prints.

Nothing heavy (numba, xarray, dask, matplotlib) is imported at start, so ``--help`` is fast.

Exit codes (also in ``lsmstudy --help`` and docs/study-file.md):

    0  done (status: every case done)
    1  some cases failed (run), or are failed or missing (status)
    2  bad input: the study or case file, an option, a case id
    3  the case left what the model can represent (case)
    4  another run of the study is in progress (run)
    5  the results folder holds another study's results, or results of an older version of
       this study file (report, show)
    6  the file system or the cluster refused: a folder that cannot be written, a scheduler
       that cannot be reached
  130  interrupted (Ctrl-C); finished cases are kept
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tomllib
from pathlib import Path
from typing import Annotated

import typer

from lsmstudy import __version__

EXIT_CODES = """\b
Exit codes:
  0    done (status: every case done)
  1    cases failed (run), or failed or missing (status)
  2    bad input (study or case file, option, case id)
  3    the case is outside what the model can represent (case)
  4    another run of this study is in progress (run)
  5    the results belong to another study file, or to an older version of this one
  6    the file system or the cluster refused (read-only folder, unreachable scheduler)
  130  interrupted; finished cases are kept"""

HELP = f"""lsmstudy: lattice-spring parameter studies of shock fracture in porous ceramics.

\b
Examples:
  lsmstudy plan studies/quick.toml      the cases and their cost; runs nothing
  lsmstudy run studies/quick.toml       run what is not done (resumable)
  lsmstudy status studies/quick.toml    done, failed, missing; a table per swept point
  lsmstudy report studies/quick.toml    figures, report.md and the table
  lsmstudy show studies/quick.toml --case 3f2a
  lsmstudy prune studies/quick.toml --yes
  lsmstudy converge studies/accuracy/dense-300.toml   the speed-accuracy table

{EXIT_CODES}
"""

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help=HELP,
    context_settings={"help_option_names": ["-h", "--help"]},
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"lsmstudy {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="print the version"),
    ] = False,
) -> None:
    """lsmstudy: lattice-spring parameter studies of shock fracture in porous ceramics."""
    threads = os.environ.get("NUMBA_NUM_THREADS")
    if threads is not None and not (threads.strip().isdigit() and int(threads) >= 1):
        _fail(f"NUMBA_NUM_THREADS={threads!r}: must be a whole number >= 1, or unset")


def _fail(message: str, code: int = 2) -> None:
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code)


def _os_error(exc: OSError, what: str) -> None:
    """A file-system refusal as one line (exit 6)."""
    where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
    reason = exc.strerror or str(exc)
    _fail(f"{what}: {reason}{where}", 6)


def _refuse_foreign(file: Path, study, how: str = "", allow: bool = False):
    """The one refusal of a results folder another study file owns (exit 5); returns the
    folder's (state, record) where it is not refused (``allow``: run's --replace)."""
    from lsmstudy.study.header import foreign_message
    from lsmstudy.study.provenance import ownership

    state, rec = ownership(study)
    if state == "foreign" and not allow:
        _fail(foreign_message(file, study.output, rec, how), 5)
    return state, rec


def _scheduler_unreachable(exc) -> None:
    typer.secho(f"error: {exc}", fg=typer.colors.RED, err=True)
    # end now: the abandoned attempt (or the failed client's finaliser) would otherwise hold
    # the exit, or print a traceback of its own; the lock is released already
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(6)


def _read_toml(path: Path) -> dict:
    from lsmstudy.study.spec import StudyError, read_text

    try:
        return tomllib.loads(read_text(path))
    except StudyError as exc:
        _fail(str(exc))
    except tomllib.TOMLDecodeError as exc:
        _fail(f"{path}: not valid TOML: {exc}")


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
        if note:
            typer.echo(f"note: {note}", err=True)
        ds = simulate(case, threads=threads or None, progress=bar)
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


class Limits:
    """What plan and run refuse before anything is built (each raisable by its option)."""

    def __init__(self, max_cases=None, max_memory=None, max_core_hours=None):
        from lsmstudy.study.spec import MAX_CASES

        self.max_cases = max_cases or MAX_CASES
        self.max_memory = max_memory
        self.max_core_hours = max_core_hours or MAX_CORE_HOURS


MAX_CORE_HOURS = 10_000.0  # a study estimated above this is refused (--max-core-hours)

MaxCases = Annotated[
    int | None,
    typer.Option(min=1, help="refuse a study of more cases (default 100000)"),
]
MaxMemory = Annotated[
    float | None,
    typer.Option(
        min=0.001, help="refuse a case estimated to need more GiB (default: this machine's memory)"
    ),
]
MaxCoreHours = Annotated[
    float | None,
    typer.Option(min=0.001, help="refuse a study estimated at more core-hours (default 10000)"),
]


def _load(study_file: Path, check: bool = True, limits: Limits | None = None):
    """The study, checked (every case resolved and, with ``check``, buildable and within
    ``limits``: sizes estimated before anything is allocated)."""
    from lsmstudy.study.cost import case_costs, physical_memory
    from lsmstudy.study.reader import read_study
    from lsmstudy.study.spec import MAX_CASES, StudyError

    limits = limits or Limits()
    try:
        study = read_study(study_file, max_cases=limits.max_cases or MAX_CASES)
        memory = limits.max_memory * 2**30 if limits.max_memory else physical_memory()
        sizes = _sizes(study, memory) if check else {}
    except StudyError as exc:
        _fail(str(exc))
    if check:
        hours = sum(case_costs(sizes).values()) / 3600
        if hours > limits.max_core_hours:
            _fail(
                f"{study_file}: the study is estimated at {_hours(hours)} core-hours, more than "
                f"the limit of {_hours(limits.max_core_hours)} (--max-core-hours raises it)"
            )
    return study, sizes


def _flyer_notes(study) -> None:
    from lsmstudy.study.cost import flyer_notes

    for note in flyer_notes(study.cases, study.flyer_key):
        typer.echo(f"note: {note}", err=True)


def _sizes(study, max_memory: float | None = None) -> dict:
    from lsmstudy.study.cost import describe_cases
    from lsmstudy.study.spec import StudyError, in_case

    def where(c, exc):
        return StudyError(study.path, exc.key, f"{exc.message}{in_case(c.swept)}")

    return describe_cases(study.cases, where, max_memory, study.point_key)


def _hours(h: float) -> str:
    """Core-hours as a reader can compare them: 12,000 and 0.0012, never 0 against 0."""
    return f"{h:,.0f}" if h >= 10 else f"{h:.2g}"


PLAN_ROWS = 40  # rows of the case table before it is cut (all with --all)


def _seconds(s: float) -> str:
    if s < 0.1:
        return "under 0.1 s" if s > 0 else "0 s"
    if s < 10:
        return f"{s:.1f} s"
    if s < 3600:
        return f"{s:.0f} s"
    return f"{s / 3600:.1f} h"


@app.command(
    "plan",
    epilog="\b\nExamples:\n  lsmstudy plan studies/quick.toml\n  lsmstudy plan big.toml --all",
)
def plan_command(
    study_file: Annotated[Path, typer.Argument(help="study file (TOML)")],
    all_rows: Annotated[bool, typer.Option("--all", help="list every case")] = False,
    max_cases: MaxCases = None,
    max_memory: MaxMemory = None,
    max_core_hours: MaxCoreHours = None,
) -> None:
    """List a study's cases, their size and estimated cost, without running anything."""
    from lsmstudy.study.cost import PLAN_RATE, case_costs, expected_steps, strip_lines
    from lsmstudy.study.provenance import case_states
    from lsmstudy.study.spec import plural

    study, sizes = _load(study_file, limits=Limits(max_cases, max_memory, max_core_hours))
    _flyer_notes(study)
    keys = study.swept_keys
    states = case_states(study)
    head = ["case", *keys, "particles", "steps", "est. core-s", "state"]
    rows = []
    total = 0.0
    costs = case_costs(sizes)
    for c in study.cases:
        sz = sizes[c.id]
        cost = costs[c.id]
        total += cost if states[c.id] != "done" else 0.0
        if all_rows or len(rows) < PLAN_ROWS:
            rows.append(
                [c.id, *[f"{c.swept[k]:g}" if isinstance(c.swept[k], float) else str(c.swept[k])
                         for k in keys],
                 str(sz["n_particles"]), str(expected_steps(sz)), f"{cost:.2g}", states[c.id]]
            )  # fmt: skip
    widths = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) for r in rows]
    if len(study.cases) > len(rows):
        lines.append(f"... and {len(study.cases) - len(rows)} more (--all lists every case)")
    typer.echo("\n".join(lines))

    cores = os.cpu_count() or 1
    left = sum(1 for s in states.values() if s != "done")
    typer.echo(
        f"{plural(len(study.cases), 'case')}, {left} to run: about {_seconds(total)} of one "
        f"core (~{_seconds(total / cores)} on {plural(cores, 'core')}, at "
        f"{PLAN_RATE / 1e6:.0f} M particle-steps/s per core, plus about 0.3 s per case, 1 s per "
        "worker and 1 s to start the cluster)"
    )
    for line in strip_lines(sizes):  # what the narrowest periodic strip saves (model.strip)
        typer.echo(line)
    typer.echo(f"results go to {study.cases_dir}/ and {study.output / 'study.nc'}")


@app.command(
    "run",
    epilog="\b\nExamples:\n  lsmstudy run studies/quick.toml --workers 2\n"
    "  lsmstudy run study.toml --scheduler tcp://10.0.0.5:8786\n\n" + EXIT_CODES,
)
def run_command(
    study_file: Annotated[Path, typer.Argument(help="study file (TOML)")],
    workers: Annotated[
        int,
        typer.Option(min=0, help="local worker processes (0: one per core, at most one per case)"),
    ] = 0,
    scheduler: Annotated[
        str | None, typer.Option(help="address of a running dask scheduler, tcp://HOST:PORT")
    ] = None,
    force: Annotated[bool, typer.Option(help="rerun cases that are already done")] = False,
    fail_fast: Annotated[bool, typer.Option(help="stop at the first failed case")] = False,
    threads: Annotated[
        int, typer.Option(min=0, help="numba threads per case (0: the cores left per worker)")
    ] = 0,
    timeout: Annotated[
        float, typer.Option(min=0.1, help="seconds to wait for --scheduler to answer")
    ] = 20.0,
    replace: Annotated[
        bool,
        typer.Option(help="take over a results folder that holds another study file's results"),
    ] = False,
    max_cases: MaxCases = None,
    max_memory: MaxMemory = None,
    max_core_hours: MaxCoreHours = None,
) -> None:
    """Run a study's cases (what is not done yet) and write study.nc."""
    from lsmstudy.study.provenance import failure_line
    from lsmstudy.study.runner import SchedulerUnreachable, StudyBusy, run_study
    from lsmstudy.study.spec import plural

    study, sizes = _load(study_file, limits=Limits(max_cases, max_memory, max_core_hours))
    _flyer_notes(study)
    from lsmstudy.study.cost import case_costs

    costs = case_costs(sizes)
    _refuse_foreign(study_file, study, ", or pass --replace to take the folder over", replace)
    try:
        summary = run_study(
            study,
            workers=workers or None,
            scheduler=scheduler,
            force=force,
            fail_fast=fail_fast,
            threads=threads or None,
            echo=typer.echo,
            connect_timeout=timeout,
            costs=costs,
        )
    except StudyBusy as exc:
        _fail(f"{study_file}: {exc}", 4)
    except SchedulerUnreachable as exc:
        _scheduler_unreachable(exc)
    except OSError as exc:
        _os_error(exc, f"{study_file}: cannot write the results in {study.output}")
    typer.echo(
        f"{plural(len(summary.done), 'case')} done, {len(summary.failed)} failed, "
        f"{len(summary.skipped)} already done; {summary.wall_time:.1f} s"
    )
    for cid in summary.failed:
        status, first = failure_line(study, cid)
        typer.echo(f"  failed {cid} ({status}): {first}")
    if summary.failed:
        typer.echo(f"  (tracebacks in {study.cases_dir}/<id>.failed.json)")
    if summary.orphans:
        typer.echo(
            f"{plural(summary.orphans, 'file')} in {study.cases_dir} "
            f"{'belongs' if summary.orphans == 1 else 'belong'} to no case of this "
            "study (an older version of the file?); 'lsmstudy prune' lists and deletes them"
        )
    if summary.combined:
        typer.echo(f"wrote {summary.combined}")
    if summary.interrupted:
        typer.echo("interrupted: finished cases are kept; run again to resume")
        raise typer.Exit(130)
    if summary.failed:
        raise typer.Exit(1)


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
    from lsmstudy.study.provenance import case_states, failure_line
    from lsmstudy.study.runner import StudyBusy
    from lsmstudy.study.spec import StudyError, plural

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
            typer.echo(
                f"{plural(len(summary.done), 'case')} done, {len(summary.failed)} failed, "
                f"{len(summary.skipped)} already done; {summary.wall_time:.1f} s"
            )
            for cid in summary.failed:
                status, first = failure_line(study, cid)
                typer.echo(f"  failed {cid} ({status}): {first}")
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
        calibrate,
        check_diameters,
        estimate,
        load,
        report,
    )
    from lsmstudy.study.runner import StudyBusy
    from lsmstudy.study.spec import StudyError

    try:
        plan = load(file)
    except StudyError as exc:  # CalibrateError, and a file that cannot be read
        _fail(str(exc))
    except OSError as exc:
        _os_error(exc, f"{file}: cannot read it")
    from lsmstudy.analysis.calibrate import _study

    _refuse_foreign(file, _study(plan, []))
    try:
        est = estimate(plan)
    except StudyError as exc:
        _fail(str(exc))
    stages = ", ".join(f"{s} {n} ({_seconds(c)})" for s, (n, c) in est["stages"].items())
    typer.echo(
        f"{file}: first round {est['cases']} cases, about {_seconds(est['first_round'])} of one "
        f"core ({stages}); at most {est['most_cases']} cases, about {_seconds(est['most'])}, "
        f"if every round runs; results in {plan.output / 'cases'}"
    )
    if plan_only:
        return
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
    from lsmstudy.study.spec import StudyError

    try:
        plan = load(file)
    except StudyError as exc:  # ExploreError, and a file that cannot be read
        _fail(str(exc))
    except OSError as exc:
        _os_error(exc, f"{file}: cannot read it")
    _refuse_foreign(file, _study(plan, [])[0])
    try:
        est = estimate(plan)
    except StudyError as exc:
        _fail(str(exc))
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


def _print_table(ds, title: str) -> None:
    from lsmstudy.analysis.report import SUMMARY_NOTE, format_table, summary

    head, rows = summary(ds)
    if not rows:
        return
    typer.echo(title)
    typer.echo(format_table(head, rows))
    typer.echo(f"({SUMMARY_NOTE})")


@app.command("status", epilog="\b\nExample:\n  lsmstudy status studies/quick.toml\n\n" + EXIT_CODES)
def status_command(
    study_file: Annotated[Path, typer.Argument(help="study file (TOML)")],
    table: Annotated[bool, typer.Option(help="the summary table per swept point")] = True,
) -> None:
    """Report done, failed, missing and corrupt cases from the result files alone; exit 1
    unless every case is done."""
    from lsmstudy.study.provenance import case_report, failure_line, orphans, ownership
    from lsmstudy.study.spec import plural, swept_label

    study, _ = _load(study_file, check=False)
    report = case_report(study)
    states = {cid: state for cid, (state, _) in report.items()}
    kinds = ("done", "failed", "missing", "corrupt")
    counts = {k: sum(1 for v in states.values() if v == k) for k in kinds}
    corrupt = f", {counts['corrupt']} corrupt" if counts["corrupt"] else ""
    typer.echo(
        f"{study.name}: {plural(len(states), 'case')}: {counts['done']} done, "
        f"{counts['failed']} failed, {counts['missing']} missing{corrupt} ({study.cases_dir})"
    )
    for c in study.cases:
        if states[c.id] == "corrupt":
            typer.echo(
                f"  corrupt {c.id} [{swept_label(c.swept)}]: {study.case_file(c.id).name} "
                f"{report[c.id][1]} ('lsmstudy run' sets it aside and recomputes the case)"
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
    state, rec = ownership(study)
    nc = study.output / "study.nc"
    if state == "foreign":
        typer.echo(
            f"note: {study.output} was last run by another study file ({rec.get('study_file')});"
            " its study.nc and study.toml are not this study's"
        )
    elif state == "changed":
        typer.echo(
            f"note: the study file changed since its last run; {nc} is stale (run again to "
            "compute the new cases and rewrite it)"
        )
    extra = orphans(study)
    if extra and state == "foreign":
        typer.echo(
            f"{plural(len(extra), 'file')} in {study.output} {'is' if len(extra) == 1 else 'are'}"
            " another study file's results; 'lsmstudy prune' leaves them (give this study its "
            "own [study] name or output)"
        )
    elif extra:
        typer.echo(
            f"{plural(len(extra), 'file')} {'belongs' if len(extra) == 1 else 'belong'} to no "
            "case of this study (an older version of the file, or a case file set aside); "
            "'lsmstudy prune' lists them, and deletes them with --yes"
        )
    if table and counts["done"]:
        _status_table(study, nc, counts["done"])
    if counts["failed"] or counts["missing"] or counts["corrupt"]:
        raise typer.Exit(1)


# above this many finished cases, status reads only a current study.nc, not the case files
STATUS_READS = 400


def _status_table(study, nc: Path, n_done: int) -> None:
    """The summary table: from study.nc if it is this study file's as it is now, else (a run
    in progress, an edited file) from the finished cases' own files, if not too many."""
    from lsmstudy.run.dataset import open_dataset
    from lsmstudy.study.combine import StaleResults, check_current, combine

    try:
        check_current(study, nc)
        _print_table(open_dataset(nc), f"summary per swept point (from {nc}):")
        return
    except StaleResults:
        pass
    if n_done > STATUS_READS:
        typer.echo(
            f"(no summary table: {nc} is missing or stale, and reading {n_done} case files "
            "would be slow; it is written when a run ends)"
        )
        return
    _print_table(combine(study), "summary per swept point (from the finished cases' files):")


def _study_nc(study: Path) -> Path:
    from lsmstudy.study.combine import StaleResults
    from lsmstudy.study.reader import study_file_of
    from lsmstudy.study.spec import StudyError

    try:
        return study_file_of(study)
    except StaleResults as exc:
        _fail(str(exc), 5)
    except StudyError as exc:
        _fail(str(exc))


@app.command(
    "report",
    epilog="\b\nExamples:\n  lsmstudy report studies/quick.toml\n"
    "  lsmstudy report study.toml --x grains.size --hue porosity -o figs --format png,pdf\n"
    "  lsmstudy report results/x/study.nc --case 3f2a",
)
def report_command(
    study: Annotated[Path, typer.Argument(help="study file (TOML) or its study.nc")],
    case: Annotated[
        str | None, typer.Option(help="case id (or a prefix) of the damage map")
    ] = None,
    output: Annotated[
        Path | None,
        typer.Option("--output", "-o", help="folder of the figures (default: next to study.nc)"),
    ] = None,
    formats: Annotated[
        str, typer.Option("--format", help="comma-separated: png, pdf, svg")
    ] = "png",
    x: Annotated[str | None, typer.Option("--x", help="swept parameter along x")] = None,
    hue: Annotated[str | None, typer.Option(help="swept parameter of the colours")] = None,
    facet: Annotated[str | None, typer.Option(help="swept parameter of the panels")] = None,
) -> None:
    """Draw a study's figures, write report.md (an index with a sentence per figure) and print
    the summary table per swept point."""
    from lsmstudy.analysis.report import ReportError, format_table, make_report

    nc = _study_nc(study)
    fmts = tuple(f.strip().lower().lstrip(".") for f in formats.split(",") if f.strip())
    try:
        rep = make_report(nc, case=case, out=output, formats=fmts, x=x, hue=hue, facet=facet)
    except ReportError as exc:
        _fail(str(exc))
    except OSError as exc:
        _os_error(exc, f"cannot write the report in {output or nc.parent}")
    for f in rep.figures:
        if f.skipped:
            typer.echo(f"not drawn: {f.name}: {f.skipped}")
        for p in f.paths:
            typer.echo(f"wrote {p}")
    typer.echo(f"wrote {rep.index}")
    from lsmstudy.analysis.report import SUMMARY_NOTE

    typer.echo("summary per swept point:")
    typer.echo(format_table(*rep.table))
    typer.echo(f"({SUMMARY_NOTE})")


@app.command(
    "show",
    epilog="\b\nExamples:\n  lsmstudy show studies/quick.toml --case 3f2a\n"
    "  lsmstudy show results/quick/cases/3f2a9c01b2d4.nc --map damage.png",
)
def show_command(
    target: Annotated[Path, typer.Argument(help="a study file (with --case) or a case's .nc")],
    case: Annotated[str | None, typer.Option(help="case id or a prefix of it")] = None,
    damage_map: Annotated[
        Path | None, typer.Option("--map", help="also draw the case's damage map (PNG, PDF, SVG)")
    ] = None,
) -> None:
    """One case's record: its swept values, status, results, probes and (--map) damage map."""
    from lsmstudy.study.spec import StudyError

    swept = None
    if target.suffix == ".nc":
        path = target
        if not path.is_file():
            _fail(f"{path}: no such file")
    else:
        study, _ = _load(target, check=False)
        if case is None:
            _fail(f"{target}: give the case with --case ID (see 'lsmstudy status')")
        matches = [c for c in study.cases if c.id.startswith(case)]
        if len(matches) != 1:
            _fail(f"{target}: --case {case!r} matches {len(matches)} cases of this study")
        c = matches[0]
        path = study.case_file(c.id)
        swept = study.swept_keys
        from lsmstudy.study.provenance import case_file_problem

        why = case_file_problem(path, c.id)
        if why and why != "missing":
            _fail(
                f"case {c.id}: {path} {why}; it is not served ('lsmstudy run' sets it aside and "
                "recomputes the case)",
                1,
            )
        if why:
            from lsmstudy.study.provenance import failure

            if study.failed_file(c.id).exists():
                rec = failure(study, c.id)
                typer.echo(f"case {c.id}: failed ({rec.get('status')})")
                typer.echo(rec.get("message", ""))
                raise typer.Exit(1)
            _fail(f"case {c.id} has not run yet ({path} is missing)", 1)
    from lsmstudy.analysis.show import describe_case

    try:
        text, fig = describe_case(path, damage_map, swept)
    except (StudyError, ValueError) as exc:
        _fail(str(exc))
    except OSError as exc:
        _os_error(exc, f"cannot read {path} or write {damage_map}")
    typer.echo(text)
    if fig:
        typer.echo(f"wrote {fig}")


@app.command(
    "prune", epilog="\b\nExamples:\n  lsmstudy prune study.toml\n  lsmstudy prune study.toml --yes"
)
def prune_command(
    study_file: Annotated[Path, typer.Argument(help="study file (TOML)")],
    yes: Annotated[bool, typer.Option("--yes", "-y", help="delete them (default: list)")] = False,
) -> None:
    """List (or, with --yes, delete) the files in the results folder that belong to no case of
    this study: case files of an older version of the study file, their damage maps, and case
    files that 'run' set aside as corrupt. A folder another study file owns is refused
    (exit 5): nothing of another study is deleted."""
    from lsmstudy.study.provenance import kept_ids, orphans
    from lsmstudy.study.runner import StudyBusy, StudyLock
    from lsmstudy.study.spec import plural

    study, _ = _load(study_file, check=False)
    _refuse_foreign(study_file, study, "; prune deletes nothing there")
    try:
        with StudyLock(study.output) if study.output.exists() else contextlib.nullcontext():
            extra = orphans(study)
            for p in extra:
                typer.echo(f"{'deleted' if yes else 'orphan'} {p}")
                if yes:
                    if p.is_dir() and not p.is_symlink():  # a folder set aside as corrupt
                        shutil.rmtree(p)
                    else:
                        p.unlink()
            kept = kept_ids(study)
            if kept:
                owners = ", ".join(sorted(set(kept.values())))
                typer.echo(
                    f"kept: {plural(len(kept), 'case')} of the study file(s) this one took over "
                    f"with --replace ({owners}); prune deletes nothing of another study"
                )
    except StudyBusy as exc:
        _fail(f"{study_file}: {exc}", 4)
    except OSError as exc:
        _os_error(exc, f"cannot delete in {study.output}")
    if not extra:
        typer.echo(f"nothing to prune in {study.output}")
    elif not yes:
        typer.echo(f"{plural(len(extra), 'file')}; run with --yes to delete them")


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


def main() -> None:
    app()


if __name__ == "__main__":  # python -m lsmstudy.cli (it did nothing before: note 5)
    main()
