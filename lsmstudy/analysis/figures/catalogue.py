"""The catalogue of the paper's figures: each figure's study and function (``FIGURES``), and
:func:`draw`, which draws them from the studies' case files. Apart from ``runs`` (what the
figure modules share), which the figure modules import: runs <- f1..f9 <- catalogue, no circle
(the registry was the package's, and ``runs.draw`` imported it back: issue 36)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from lsmstudy.analysis.figures.f1_records import figure_records
from lsmstudy.analysis.figures.f2_snapshots import figure_snapshots
from lsmstudy.analysis.figures.f3_voids import figure_voids
from lsmstudy.analysis.figures.f4_profiles import figure_profiles
from lsmstudy.analysis.figures.f5_shielding import figure_shielding, figure_shielding_convergence
from lsmstudy.analysis.figures.f6_waves import figure_waves
from lsmstudy.analysis.figures.f7_hel import figure_hel
from lsmstudy.analysis.figures.f8_energy import figure_energy
from lsmstudy.analysis.figures.f9_flyers import figure_flyers
from lsmstudy.analysis.figures.runs import Runs, _plt

# each figure: (the study it is drawn from, its function)
FIGURES = {
    "F1": ("waves", figure_records),
    "F2": ("snapshots", figure_snapshots),
    "F3": ("shielding", figure_voids),
    "F4": ("shielding", figure_profiles),
    "F5": ("shielding", figure_shielding),
    "F6": ("waves", figure_waves),
    "F7": ("waves", figure_hel),
    "F8": ("shielding", figure_energy),
    "F9": ("flyers", figure_flyers),
    # the free-rear contrast of the shielding figures, drawn into free-rear/ (issue 18)
    "F3-free": ("shielding-free", figure_voids),
    "F4-free": ("shielding-free", figure_profiles),
    "F5-free": ("shielding-free", figure_shielding),
    "F8-free": ("shielding-free", figure_energy),
    "F5-converge": ("shielding-converge", figure_shielding_convergence),
}


def draw(studies: dict, out: Path, names: Sequence[str] | None = None, echo=print) -> list:
    """Draw the named figures (default: all of them) into ``out`` from the studies' case files."""
    names = tuple(FIGURES) if names is None else names
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    runs = {}
    drawn = []
    for name in names:
        study_name, fn = FIGURES[name]
        if study_name not in runs:
            runs[study_name] = Runs(studies[study_name])
        r = runs[study_name]
        if not r.items:
            echo(f"{name}: no finished case in {studies[study_name].output}; not drawn")
            continue
        # a variant of a figure (F3-free) is drawn into a folder of its own, under its name
        where = out / "free-rear" if name.endswith("-free") else out
        where.mkdir(parents=True, exist_ok=True)
        d = fn(r, where, plt)
        if d is None:
            echo(f"{name}: the case files of {study_name} hold nothing to draw it from; not drawn")
            continue
        # a variant is drawn by its figure's function, which names it after the figure
        d = replace(d, name=name)
        drawn.append(d)
        held = [c.held for c in d.claims]
        echo(
            f"{name}: {Path(d.path).name}; claims held {sum(bool(h) for h in held)} of {len(held)}"
        )
    return drawn
