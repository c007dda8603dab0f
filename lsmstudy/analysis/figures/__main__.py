"""The command line: ``python -m lsmstudy.analysis.figures all|run|draw [--quick] ...``.

Run the paper's studies (resumable), draw the figures, or both (``make figures``,
``make figures-quick``). Exit codes: 0 done, 2 bad input (an unknown command or figure).
"""

from __future__ import annotations

import enum
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated

import typer

from lsmstudy.analysis.figures.catalogue import FIGURES, draw
from lsmstudy.analysis.figures.runs import (
    DOC_FIGURES,
    QUICK_FIGURES,
    REPO,
    load_studies,
    run,
    write_summary,
)

PROG = "python -m lsmstudy.analysis.figures"


class What(enum.StrEnum):
    all = "all"
    run = "run"
    draw = "draw"


app = typer.Typer(
    add_completion=False,
    context_settings={"help_option_names": ["-h", "--help"]},
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
)


@app.command(help="Run the paper's studies (resumable) and draw its figures F1-F9.")
def command(
    what: Annotated[What, typer.Argument(help="run and draw, or one")],
    quick: Annotated[bool, typer.Option("--quick", help="the small versions (~6 min)")] = False,
    figures: Annotated[str, typer.Option(help="e.g. F1,F3")] = ",".join(FIGURES),
    workers: Annotated[int | None, typer.Option(help="dask workers (default: cores)")] = None,
    results: Annotated[Path | None, typer.Option(help="move the studies' results")] = None,
    out: Annotated[Path | None, typer.Option(help="where the PNGs go")] = None,
) -> None:
    studies = load_studies(quick, results)
    out = out or (QUICK_FIGURES if quick else DOC_FIGURES)
    t0 = time.perf_counter()
    wall = run(studies, workers) if what in (What.all, What.run) else {}
    t_run = time.perf_counter() - t0
    if what == What.run:
        return
    names = [n.strip() for n in figures.split(",") if n.strip()]
    unknown = [n for n in names if n not in FIGURES]
    if unknown:
        raise typer.BadParameter(
            f"unknown figure {unknown[0]!r}; known: {', '.join(FIGURES)}", param_hint="--figures"
        )
    drawn = draw(studies, out, names)
    meta = {
        "kind": "quick" if quick else "full",
        "run_seconds": wall,
        "draw_seconds": time.perf_counter() - t0 - t_run,
        "studies": {n: str(s.path.relative_to(REPO)) for n, s in studies.items()},
    }
    write_summary(drawn, out, meta)
    print(f"run {t_run:.0f} s, draw {meta['draw_seconds']:.0f} s; figures in {out}")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line on ``argv`` (default: ``sys.argv[1:]``); returns its exit code."""
    try:
        app(args=None if argv is None else list(argv), prog_name=PROG)
    except SystemExit as exc:  # Typer ends every run, a good one too, with sys.exit
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
