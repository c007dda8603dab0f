"""The commands of a study's cases and results: plan, run, status, report, show, prune."""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path
from typing import Annotated

import typer

from lsmstudy.cli.common import (
    EXIT_CODES,
    PLAN_ROWS,
    Limits,
    MaxCases,
    MaxCoreHours,
    MaxMemory,
    _check_options,
    _damaged,
    _echo_summary,
    _fail,
    _flyer_notes,
    _load,
    _os_error,
    _refuse_foreign,
    _results_error,
    _scheduler_unreachable,
    _seconds,
    app,
)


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
    from lsmstudy.study.runner import SchedulerUnreachable, StudyBusy, run_study
    from lsmstudy.study.spec import plural

    _check_options(scheduler, threads)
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
    _echo_summary(study, summary)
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
    if table and counts["done"] and counts["corrupt"]:
        # study.nc would count the corrupt cases as finished seeds
        typer.echo(
            f"(no summary table while {plural(counts['corrupt'], 'case file')} "
            f"{'is' if counts['corrupt'] == 1 else 'are'} corrupt: 'lsmstudy run' sets them "
            "aside, recomputes them and rewrites study.nc)"
        )
    elif table and counts["done"]:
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
    except OSError as exc:  # a truncated or damaged study.nc: said, and read from the cases
        if not _damaged(exc):
            _os_error(exc, f"cannot read {nc}")
        typer.echo(f"{nc} cannot be read (truncated or damaged); 'lsmstudy run' rewrites it")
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
    except OSError as exc:
        _results_error(exc, f"cannot read the results of {study}")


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
        _results_error(exc, f"cannot write the report in {output or nc.parent}")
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
        _results_error(
            exc, f"cannot read {path}" + (f" or write {damage_map}" if damage_map else "")
        )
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
