"""The paper's figures (issue 10): ``python -m lsmstudy.analysis.figures all [--quick]``.

Four studies under ``studies/paper/`` (``waves``, ``shielding``, ``snapshots``, ``flyers``;
small versions in ``studies/paper/quick/``) run on the study platform (resumable: a case already
in ``results/paper/<study>/cases/`` is not run again), and this package draws F1-F9 from their
case files. Each figure function returns what it measured and the claims it checked, which
:func:`main` writes beside the PNGs (``figures.json``, ``figures.md``). docs/figures.md says
what each figure shows and why each measure is defined as it is.

- ``measures``: the measures, each a small function of a case's records;
- ``runs``: a study's done cases, the claims and drawn figures, the shared helpers, and the
  driver (run the studies, write the summary);
- ``f1_records`` ... ``f9_flyers``: one figure each;
- ``catalogue``: which study each figure is drawn from, and the drawing of them;
- ``__main__``: the command line.
"""

from __future__ import annotations

from collections.abc import Sequence

from lsmstudy.analysis.figures.catalogue import FIGURES, draw
from lsmstudy.analysis.figures.f1_records import figure_records
from lsmstudy.analysis.figures.f2_snapshots import figure_snapshots
from lsmstudy.analysis.figures.f3_voids import figure_voids
from lsmstudy.analysis.figures.f4_profiles import figure_profiles
from lsmstudy.analysis.figures.f5_shielding import figure_shielding, figure_shielding_convergence
from lsmstudy.analysis.figures.f6_waves import figure_waves
from lsmstudy.analysis.figures.f7_hel import AHRENS_1968, figure_hel
from lsmstudy.analysis.figures.f8_energy import figure_energy
from lsmstudy.analysis.figures.f9_flyers import figure_flyers
from lsmstudy.analysis.figures.measures import (
    DEFORMATION_FRONT,
    ELASTIC_FRONT,
    ENERGY_TERMS,
    LIMIT_SPREAD,
    crossing,
    elastic_limit,
    energy_partition,
    fit_speed,
    hinge_fit,
    impedance_match,
    plane_arrivals,
    precursor,
    precursor_level,
    rise_time,
    share_in,
    shear_failure_stress,
    void_states_by_depth,
    wave_fronts,
)
from lsmstudy.analysis.figures.runs import (
    DOC_FIGURES,
    QUICK_FIGURES,
    REPO,
    STUDIES,
    STUDY_DIR,
    Claim,
    Drawn,
    Runs,
    load_studies,
    run,
    write_summary,
)


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (``__main__``) on ``argv``; returns its exit code.

    ``__main__`` is imported here, not at the top: ``python -m`` runs it as a module of its own
    after importing this package, and would warn had the package imported it already."""
    from lsmstudy.analysis.figures.__main__ import main as command_line

    return command_line(argv)


__all__ = [
    "AHRENS_1968",
    "DEFORMATION_FRONT",
    "DOC_FIGURES",
    "ELASTIC_FRONT",
    "ENERGY_TERMS",
    "FIGURES",
    "LIMIT_SPREAD",
    "QUICK_FIGURES",
    "REPO",
    "STUDIES",
    "STUDY_DIR",
    "Claim",
    "Drawn",
    "Runs",
    "crossing",
    "draw",
    "elastic_limit",
    "energy_partition",
    "figure_energy",
    "figure_flyers",
    "figure_hel",
    "figure_profiles",
    "figure_records",
    "figure_shielding",
    "figure_shielding_convergence",
    "figure_snapshots",
    "figure_voids",
    "figure_waves",
    "fit_speed",
    "hinge_fit",
    "impedance_match",
    "load_studies",
    "main",
    "plane_arrivals",
    "precursor",
    "precursor_level",
    "rise_time",
    "run",
    "share_in",
    "shear_failure_stress",
    "void_states_by_depth",
    "wave_fronts",
    "write_summary",
]
