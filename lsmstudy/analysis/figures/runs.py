"""The data of the paper's figures: a study's done cases (:class:`Runs`), what a figure checked
and drew (:class:`Claim`, :class:`Drawn`), the small helpers the figures share, and the driver
that runs the studies, draws the figures and writes ``figures.json`` and ``figures.md``.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from lsmstudy.analysis.plotting import FIGURE_STYLE, pyplot, save

REPO = Path(__file__).resolve().parents[3]
STUDY_DIR = REPO / "studies" / "paper"
STUDIES = ("waves", "shielding", "shielding-free", "shielding-converge", "snapshots", "flyers")
DOC_FIGURES = REPO / "docs" / "figures"
QUICK_FIGURES = REPO / "results" / "paper-quick" / "figures"
DPI = 130
SEED_STYLES = ("-", "--", ":", "-.")
#: a seed's marker: twelve shapes, so that a figure's eight seeds never share one (five did:
#: seeds 1 and 6 were both circles)
SEED_MARKERS = ("o", "s", "^", "D", "v", "<", ">", "p", "P", "X", "*", "h")


def seed_marker(k: int) -> str:
    """The marker of the k-th seed of a figure."""
    return SEED_MARKERS[k % len(SEED_MARKERS)]


# -- the data -------------------------------------------------------------------------------
class Runs:
    """The done cases of one study: [(swept values by short name, dataset)]."""

    SHORT = {"voids.porosity": "porosity", "drive.velocity": "velocity", "seed": "seed"}

    def __init__(self, study):
        from lsmstudy.run.dataset import open_dataset
        from lsmstudy.study.provenance import case_states

        self.study = study
        states = case_states(study)
        self.items = []
        for c in study.cases:
            if states[c.id] != "done":
                continue
            ds = open_dataset(study.case_file(c.id))
            key = {
                "porosity": c.case["voids"]["porosity"],
                "velocity": c.case["drive"]["velocity"],
                "seed": c.case["seed"],
                "flyer": c.case["drive"]["material"],
                "d": c.case["sample"]["particle_diameter"],
            }
            self.items.append((key, ds))
        self.n_cases = len(study.cases)

    def values(self, name: str) -> list:
        return sorted({k[name] for k, _ in self.items})

    def select(self, **want) -> list:
        return [(k, ds) for k, ds in self.items if all(k[n] == v for n, v in want.items())]

    def one(self, **want):
        found = self.select(**want)
        return found[0][1] if found else None

    def scene(self) -> str:
        """What was run, for a title: material, sample, resolution, flyer, rear, seeds."""
        ds = self.items[0][1]
        a = ds.attrs
        seeds = self.values("seed")
        seed_text = f"seeds {seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else f"seed {seeds[0]}"
        unsettled = sum(int(d.settled) == 0 for _, d in self.items)
        end = "settled end" if a.get("case.numerics.end_time") == "auto" else "fixed end"
        d_um = a["case.sample.particle_diameter"] * 1e6
        text = (
            f"{a.get('case.material.preset', 'custom')}, L {a['case.sample.length'] * 1e3:g} mm"
            f" x W {a['case.sample.width'] * 1e3:g} mm, d {d_um:g} um, "
            f"flyer {a['case.drive.thickness'] * 1e3:g} mm, "
            # the rear decides what spalls (issue 18): a trapped rear and a free one look alike
            f"{a.get('case.sample.rear', 'free')} rear, "
            + (
                f"voids {a['case.voids.diameter'] * 1e6:g} um"
                if any(p > 0 for p in self.values("porosity"))
                else "dense"
            )
            + f", {seed_text}, {end}"
        )
        if unsettled and end == "settled end":
            text += f" ({unsettled} unsettled)"
        return text


@dataclass
class Claim:
    text: str
    held: bool | None  # None: not checked at this size
    measured: str


@dataclass
class Drawn:
    name: str
    path: str
    caption: str
    claims: list = field(default_factory=list)
    numbers: dict = field(default_factory=dict)


def _plt():
    return pyplot(FIGURE_STYLE)


def _save(fig, out: Path, name: str, plt) -> Path:
    return save(fig, out / f"{name}.png", plt, dpi=DPI, tight=True)


def _pct(p: float) -> str:
    return f"{p * 100:g} %"


def _mean_sd(values) -> tuple[float, float]:
    v = np.asarray([x for x in values if np.isfinite(x)], float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def _ns(t) -> np.ndarray:
    return np.asarray(t) * 1e9


# -- the driver ------------------------------------------------------------------------------
def load_studies(quick: bool, output: Path | None = None) -> dict:
    """The paper's studies (``quick``: the small versions); ``output`` moves their results."""
    from lsmstudy.study.spec import load_study

    folder = STUDY_DIR / "quick" if quick else STUDY_DIR
    studies = {}
    for name in STUDIES:
        study = load_study(folder / f"{name}.toml")
        if output is not None:
            study.output = Path(output) / name
        studies[name] = study
    return studies


def run(studies: dict, workers: int | None = None, echo=print) -> dict:
    """Run what is missing of each study (resumable); returns wall seconds per study."""
    from lsmstudy.study.runner import run_study

    wall = {}
    for name, study in studies.items():
        t0 = time.perf_counter()
        summary = run_study(study, workers=workers, echo=echo)
        wall[name] = time.perf_counter() - t0
        if summary.failed:
            echo(f"{name}: {len(summary.failed)} cases failed (see {study.cases_dir})")
    return wall


def write_summary(drawn: list, out: Path, meta: dict) -> Path:
    """figures.json (every number) and figures.md (claims and captions) beside the PNGs."""

    def clean(x):
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        if isinstance(x, float | np.floating):
            return None if not np.isfinite(x) else round(float(x), 6)
        if isinstance(x, np.integer):
            return int(x)
        return x

    def relative(path: str) -> str:
        """A figure's path relative to the repository (else to figures.json's folder), so
        that a redraw on another machine leaves the file as it was."""
        p = Path(path).resolve()
        for base in (REPO, out.resolve()):
            if p.is_relative_to(base):
                return p.relative_to(base).as_posix()
        return os.path.relpath(p, out.resolve())

    figures = [{**asdict(d), "path": relative(d.path)} for d in drawn]
    (out / "figures.json").write_text(
        json.dumps(clean({"meta": meta, "figures": figures}), indent=1)
    )
    lines = [f"# Figures ({meta.get('kind', '')})", ""]
    for d in drawn:
        lines += [f"## {d.name}: {Path(d.path).name}", "", d.caption, ""]
        for c in d.claims:
            mark = {True: "held", False: "NOT held", None: "not checked"}[c.held]
            lines.append(f"- {mark}: {c.text} ({c.measured})")
        lines.append("")
    path = out / "figures.md"
    path.write_text("\n".join(lines))
    return path
