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

import os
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


def _check_options(scheduler: str | None = None, threads: int = 0) -> None:
    """Refuse a blank --scheduler (it was ignored, and a local cluster started) and more
    --threads than this machine has cores where the cases run here (exit 2)."""
    if scheduler is not None and not scheduler.strip():
        _fail("--scheduler '': give tcp://HOST:PORT, or leave the option out for a local cluster")
    cores = os.cpu_count() or 1
    if threads > cores and not scheduler:
        _fail(
            f"--threads {threads}: this machine has {cores} cores, and the cases run here; give "
            f"at most {cores} (0: the cores left per worker)"
        )


def _damaged(exc: OSError) -> str | None:
    """The file a netCDF read failed on (netCDF4 raises OSError with a negative errno and the
    file's name: "NetCDF: HDF error", "Unknown file format"), or None for any other OSError."""
    name = getattr(exc, "filename", None)
    if name and str(name).endswith(".nc") and (exc.errno or 0) < 0:
        return str(name)
    return None


def _read_error(exc: OSError, what: str = "") -> None:
    """A results file that cannot be read, said as a read (exit 6), with what to do."""
    damaged = _damaged(exc)
    reason = exc.strerror or str(exc)
    _fail(
        f"{what}cannot read {damaged}: it is truncated or damaged ({reason}); run the study "
        "again: 'lsmstudy run' rewrites study.nc, and sets a damaged case file aside and runs "
        "its case again",
        6,
    )


def _results_error(exc: OSError, what: str) -> None:
    """An OSError on the results: a damaged netCDF file said as a read (``_read_error``),
    anything else as the file system's refusal of ``what`` (exit 6 either way)."""
    if _damaged(exc):
        _read_error(exc)
    _os_error(exc, what)


def _load_with_estimate(load, estimate, file: Path):
    """(plan, estimate) of an explore or material file: a bad file, or a plan whose cases
    cannot be built, refused with its message (exit 2); a file that cannot be read, exit 6."""
    from lsmstudy.study.spec import StudyError

    try:
        plan = load(file)
    except StudyError as exc:  # ExploreError, CalibrateError, a file that cannot be read
        _fail(str(exc))
    except OSError as exc:
        _os_error(exc, f"{file}: cannot read it")
    try:
        return plan, estimate(plan)
    except StudyError as exc:
        _fail(str(exc))


def _echo_summary(study, summary) -> None:
    """A run's counts, and each failed case's first line (run and converge)."""
    from lsmstudy.study.provenance import failure_line
    from lsmstudy.study.spec import plural

    typer.echo(
        f"{plural(len(summary.done), 'case')} done, {len(summary.failed)} failed, "
        f"{len(summary.skipped)} already done; {summary.wall_time:.1f} s"
    )
    for cid in summary.failed:
        status, first = failure_line(study, cid)
        typer.echo(f"  failed {cid} ({status}): {first}")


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
