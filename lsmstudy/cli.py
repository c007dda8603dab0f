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
