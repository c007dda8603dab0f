"""``python -m lsmstudy.analysis.converge document TEMPLATE OUT FILE...``: docs/accuracy.md from
its template and the convergence files' reports (make accuracy's last step), a Typer app in the
style of ``lsmstudy`` (lsmstudy/cli/)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from lsmstudy.analysis.converge.document import document
from lsmstudy.analysis.converge.plan import ConvergeError

PROG = "python -m lsmstudy.analysis.converge"

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help=f"""The convergence studies' documentation (issue 9).

\b
Example:
  {PROG} document studies/accuracy/accuracy.md.in docs/accuracy.md studies/accuracy/*.toml
""",
    context_settings={"help_option_names": ["-h", "--help"]},
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """The convergence studies' documentation (issue 9)."""


@app.command("document")
def document_command(
    template: Annotated[Path, typer.Argument(help="the template (docs/accuracy.md.in)")],
    out: Annotated[Path, typer.Argument(help="the document to write; its figures go beside it")],
    # strings, not paths: {{commands}} prints each file as it was given
    files: Annotated[list[str], typer.Argument(help="convergence files with their reports")],
) -> None:
    """Fill in the template's {{summary}}, {{table NAME}}, {{recommendation NAME}}, {{figure
    NAME error_cost|pareto}} and {{commands}} from the reports of 'lsmstudy converge', and
    copy the figures into a folder beside the document."""
    try:
        written = document(template, out, files)
    except ConvergeError as exc:
        typer.secho(f"error: {exc}", fg=typer.colors.RED, err=True)
        raise typer.Exit(2) from None
    typer.echo(f"wrote {written}")


def main(argv: list | None = None) -> None:
    app(args=argv, prog_name=PROG)


if __name__ == "__main__":  # pragma: no cover
    main()
