"""What a study swept and how its report lays it out: reading ``study.nc``, choosing the
axes (x, colour, panels) from the swept parameters, selecting cases, and the summary table per
swept point (printed by ``status`` and ``report``, written into ``report.md``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

MAX_PANELS = 12
# what a layout axis prefers, in order, when the user does not choose
PREFERRED_X = ("impact_velocity", "porosity", "void_diameter")


class ReportError(ValueError):
    """The report cannot be made as asked (names what is wrong)."""


# -- reading ------------------------------------------------------------------------------
def load(study_nc: Path):
    """``study.nc``, loaded; a clear error for a file that is not one."""
    from lsmstudy.run.dataset import open_dataset

    try:
        ds = open_dataset(study_nc)
    except OSError as exc:
        raise ReportError(f"{study_nc}: not a readable netCDF file ({exc})") from None
    if "status" not in ds or "case" not in ds.dims:
        hint = " (a single case's file: see it with 'lsmstudy show')" if "case" in ds.attrs else ""
        raise ReportError(f"{study_nc}: not a study's study.nc{hint}")
    return ds


def final_value(ds, name: str) -> np.ndarray:
    """Per case, the last non-NaN sample of a time series (runs of one study may end at
    different times, so the union of their times is NaN-padded)."""
    if name not in ds:
        return np.full(ds.sizes["case"], np.nan)
    values = ds[name].transpose("case", "time").values
    out = np.full(values.shape[0], np.nan)
    for i, row in enumerate(values):
        ok = np.flatnonzero(np.isfinite(row))
        if ok.size:
            out[i] = row[ok[-1]]
    return out


def peak_value(ds, name: str) -> np.ndarray:
    if name not in ds:
        return np.full(ds.sizes["case"], np.nan)
    values = ds[name].transpose("case", "time").values
    with np.errstate(all="ignore"):
        finite = np.isfinite(values).any(axis=1)
        out = np.where(finite, np.nanmax(np.where(np.isfinite(values), values, -np.inf), 1), np.nan)
    return out


def per_case(ds, name: str, default=np.nan) -> np.ndarray:
    """A per-case scalar, or ``default`` for every case where the files do not hold it."""
    if name in ds and ds[name].dims == ("case",):
        return ds[name].values.astype(float)
    return np.full(ds.sizes["case"], default, dtype=float)


# -- layout -------------------------------------------------------------------------------
@dataclass
class Layout:
    """Which swept parameter goes where (coordinate names of ``study.nc``)."""

    factors: list  # [[lead, zipped...], ...], the study's sweep factors
    x: str | None
    hue: str | None
    facets: list = field(default_factory=list)
    seeds: bool = False  # the study sweeps seeds

    @property
    def varying(self) -> list[str]:
        return [n for n in (self.x, self.hue, *self.facets) if n]


def factor_names(ds) -> list[list[str]]:
    return json.loads(ds.attrs.get("swept", "[]"))


def choose_layout(ds, x=None, hue=None, facet=None) -> Layout:
    factors = factor_names(ds)
    leads = [f[0] for f in factors if f[0] != "seed"]
    names = {n: f[0] for f in factors for n in f}  # a zipped name stands for its factor
    seeds = any(f[0] == "seed" for f in factors)
    chosen = {}
    from lsmstudy.study.spec import coordinate_name

    for role, name in (("x", x), ("hue", hue), ("facet", facet)):
        if name is None:
            continue
        name = coordinate_name(name)  # "drive.velocity" is the coordinate impact_velocity
        if name == "seed":
            raise ReportError(
                f"--{role} seed: seeds are never a layout axis; each figure shows every seed "
                "and their mean and spread"
            )
        if name not in names:
            known = ", ".join(n for f in factors for n in f if n != "seed") or "none"
            raise ReportError(f"--{role} {name}: not a swept parameter of this study ({known})")
        if names[name] in chosen.values():
            raise ReportError(f"--{role} {name}: already used for another axis")
        chosen[role] = names[name]
    rest = [n for n in leads if n not in chosen.values()]
    if "x" not in chosen and rest:
        pick = next((n for n in PREFERRED_X if n in rest), rest[0])
        chosen["x"] = pick
        rest.remove(pick)
    if "hue" not in chosen and rest:
        chosen["hue"] = rest.pop(0)
    facets = [chosen["facet"]] if "facet" in chosen else []
    facets += rest
    return Layout(factors, chosen.get("x"), chosen.get("hue"), facets, seeds)


def _zipped(layout: Layout, lead: str) -> list[str]:
    for f in layout.factors:
        if f[0] == lead:
            return f
    return [lead]


def _scale(ds, name: str) -> tuple[float, str]:
    """(factor, unit) to show a coordinate in: lengths in um or mm, others in SI."""
    unit = ds[name].attrs.get("units", "") if name in ds.variables else ""
    if unit == "m":
        values = np.abs(ds[name].values.astype(float))
        big = np.nanmax(values) if values.size and np.isfinite(values).any() else 0.0
        return (1e3, "mm") if big >= 1e-3 else (1e6, "um")
    if unit == "m s-1":
        return 1.0, "m/s"
    return 1.0, "" if unit in ("1", "") else unit


def _value_text(ds, name: str, value) -> str:
    if isinstance(value, str):
        return value
    factor, unit = _scale(ds, name)
    return f"{float(value) * factor:g}" + (f" {unit}" if unit else "")


def point_label(ds, layout: Layout, lead: str, value) -> str:
    """``impact velocity 600 m/s`` or, for a zip group, every zipped parameter's value."""
    i = int(np.flatnonzero(_match(ds[lead].values, value))[0])
    parts = []
    for name in _zipped(layout, lead):
        parts.append(f"{_pretty(name)} {_value_text(ds, name, ds[name].values[i])}")
    return ", ".join(parts)


def _pretty(name: str) -> str:
    return name.replace("_", " ")


def axis_label(ds, name: str) -> str:
    _, unit = _scale(ds, name)
    return _pretty(name) + (f" ({unit})" if unit else "")


def _match(values: np.ndarray, value) -> np.ndarray:
    if isinstance(value, str) or values.dtype.kind in "OUS":
        return values.astype(str) == str(value)
    return np.isclose(values.astype(float), float(value), rtol=1e-12, atol=0.0)


def levels(ds, name: str | None) -> list:
    """The values a layout axis takes, in sorted order ([None] for no axis)."""
    if name is None:
        return [None]
    values = ds[name].values
    if values.dtype.kind in "OUS":
        return list(dict.fromkeys(values.astype(str)))
    return sorted(set(values.astype(float).tolist()))


def select(ds, ok: np.ndarray, *points: dict) -> np.ndarray:
    """Indices of the ``ok`` cases with the given coordinate values (a None name or value:
    any)."""
    mask = ok.copy()
    fixed = {k: v for p in points for k, v in p.items()}
    for name, value in fixed.items():
        if name is not None and value is not None:
            mask &= _match(ds[name].values, value)
    return np.flatnonzero(mask)


def facet_points(ds, layout: Layout) -> list[dict]:
    """Every combination of the facet parameters' values that has cases."""
    combos = [{}]
    for name in layout.facets:
        combos = [{**c, name: v} for c in combos for v in levels(ds, name)]
    return combos


def seeds_of(ds, idx: np.ndarray) -> list:
    if "seed" in ds.coords:
        return [int(s) for s in ds["seed"].values[idx]]
    return [0] * len(idx)


# -- the summary table --------------------------------------------------------------------
def _mean_spread(values: np.ndarray, scale: float, fmt: str) -> str:
    values = values[np.isfinite(values)] * scale
    if values.size == 0:
        return "-"
    if values.size == 1:
        return format(values[0], fmt)
    return f"{format(values.mean(), fmt)} ± {format(values.std(ddof=1), fmt)}"


def summary(ds, layout: Layout | None = None) -> tuple[list[str], list[list[str]]]:
    """One row per swept point (every swept parameter but the seed): mean ± standard
    deviation over the point's finished seeds of shielded and damaged depth (mm), final damage
    fraction, peak free-surface velocity (m/s), and how many runs settled."""
    layout = layout or choose_layout(ds)
    status = ds["status"].values.astype(str)
    ok = status == "ok"
    shielded = per_case(ds, "shielded_depth")
    damaged = per_case(ds, "damaged_depth")
    severe = per_case(ds, "severe_fracture")
    settled = per_case(ds, "settled")
    fraction = final_value(ds, "damage_fraction")
    peak = peak_value(ds, "free_surface_velocity")
    names = layout.varying
    head = [_pretty(n) for n in names] + list(SUMMARY_COLUMNS)
    rows = []
    points = [{}]
    for name in names:
        points = [{**p, name: v} for p in points for v in levels(ds, name)]
    for point in points:
        every = select(ds, np.ones_like(ok), point)
        if every.size == 0:
            continue
        idx = select(ds, ok, point)
        row = [_value_text(ds, n, point[n]) for n in names]
        row.append(f"{idx.size}/{every.size}")
        if idx.size == 0:
            bad = sorted(set(status[every]))
            rows.append(row + [f"({', '.join(bad)})"] + [""] * 4)
            continue
        none = idx[severe[idx] == 0]
        with_severe = idx[severe[idx] != 0]
        if none.size == idx.size:
            text = "no severe damage"
        else:
            text = _mean_spread(shielded[with_severe], 1e3, ".3f")
            if none.size:
                text += f" ({none.size} of {idx.size}: no severe damage)"
        row.append(text)
        row.append(_mean_spread(damaged[idx], 1e3, ".3f"))
        row.append(_mean_spread(fraction[idx], 1.0, ".4f"))
        row.append(_mean_spread(peak[idx], 1.0, ".1f"))
        known = np.isfinite(settled[idx])
        row.append(
            f"{int(np.sum(settled[idx][known] == 1))}/{idx.size}" if known.any() else "not recorded"
        )
        rows.append(row)
    return head, rows


def format_table(head: list[str], rows: list[list[str]], markdown: bool = False) -> str:
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)
    widths = [
        max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(head)
    ]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)).rstrip()]
    lines += ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    return "\n".join(lines)


SUMMARY_COLUMNS = ("seeds ok", "shielded depth (mm)", "damaged depth (mm)", "damage fraction",
                   "peak free-surface v (m/s)", "settled")  # fmt: skip
SUMMARY_NOTE = (
    "mean ± standard deviation over each point's finished seeds; 'no severe damage': no slab "
    "reached the severe-damage threshold, so there is no shielded depth, which is not shielding; "
    "the peak free-surface v includes the wave front's overshoot, about 2 % above the plateau "
    "on the damped default lattice (26 % undamped; docs/model.md section 3), and for a flyer of "
    "the target's material the plateau is the impact velocity: compare plateaus, not peaks"
)


# -- figures ------------------------------------------------------------------------------
