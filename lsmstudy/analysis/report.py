"""A study's report: figures for any sweep, a summary table, and an index (``report.md``).

The report reads ``study.nc`` (and, for the damage map, one case file); it never runs a
simulation. Its layout comes from what the study swept:

- ``x``: the parameter along the horizontal axis of the scalar figures (default: the impact
  velocity if swept, else the first swept parameter that is not the seed);
- ``hue``: one line (colour) per value (default: the next swept parameter);
- ``facet``: one panel per value of every remaining swept parameter (together).

Seeds are never a layout axis: every figure shows each seed (its own marker or line style)
and their mean, with the spread (standard deviation) as error bars or a band, and says so. No
figure averages over a parameter that varies. A figure that cannot be drawn meaningfully is
not written, and the report says why (in the terminal and in ``report.md``).

Figures (``<name>.png``, or the formats asked for):

- ``free_surface_velocity``: free-surface velocity against time since impact, one panel per
  value of ``x`` and the facets, one colour per ``hue`` value, one line style per seed;
- ``damage_profile``: broken / initial bonds per slab against depth, panels and colours as
  above; the line is the mean over seeds, the band their min to max, the dashed line the
  severe-damage threshold (``outputs.severe_damage``) that defines damaged and shielded depth;
- ``shielding``: shielded and damaged depth against ``x`` (mean and standard deviation over
  seeds; each seed a small marker); the dotted line is the sample length; a point whose runs
  have no severe damage anywhere has no shielded depth and is listed as such, not drawn;
- ``damage_fraction``: final broken / initial bonds against ``x``, as ``shielding``;
- ``damage_map_<id>``: every particle of one case at its rest position, coloured by its
  broken / initial bonds; the case is the finished one with the largest final damage
  fraction (the first in the study's order on a tie), or ``--case``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lsmstudy.analysis.layout import (  # noqa: F401 (the report's names, re-exported)
    MAX_PANELS,
    PREFERRED_X,
    SUMMARY_COLUMNS,
    SUMMARY_NOTE,
    Layout,
    ReportError,
    _match,
    _mean_spread,
    _pretty,
    _scale,
    _value_text,
    _zipped,
    axis_label,
    choose_layout,
    facet_points,
    factor_names,
    final_value,
    format_table,
    levels,
    load,
    peak_value,
    per_case,
    point_label,
    seeds_of,
    select,
    summary,
)

FORMATS = ("png", "pdf", "svg")
SEED_MARKERS = "os^Dv<>pPX*h"
SEED_STYLES = ["-", "--", ":", "-.", (0, (5, 1, 1, 1)), (0, (1, 3))]


def _plt():
    from lsmstudy.analysis.plotting import pyplot

    return pyplot()


@dataclass
class Figure:
    name: str
    text: str
    paths: list = field(default_factory=list)
    skipped: str = ""


def _colours(plt, n: int, cmap: str = "viridis"):
    from lsmstudy.analysis.plotting import colours

    return colours(plt, n, cmap)


def _grid(plt, n: int, width: float = 4.2, height: float = 3.4):
    cols = min(n, 4)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(max(width * cols, 5.6), height * rows + 0.8), squeeze=False,
        sharey=True,
    )  # fmt: skip
    axes = list(axes.ravel())
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes[:n]


def _save(fig, out: Path, name: str, formats, plt, dpi: int = 120) -> list[Path]:
    fig.tight_layout()
    paths = [out / f"{name}.{fmt}" for fmt in formats]
    for path in paths:
        fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return paths


def _title(ds, what: str) -> str:
    """The study's name and what the figure shows; a second line if some runs did not settle
    (their end state, which the figure shows, may still have been changing)."""
    title = f"{ds.attrs.get('study_name', 'study')}: {what}"
    ok = ds["status"].values.astype(str) == "ok"
    settled = per_case(ds, "settled")[ok]
    unsettled = int(np.sum(settled == 0))
    if unsettled:
        title += (
            f"\n({unsettled} of {ok.sum()} runs did not settle: their end state may still change)"
        )
    return title


def _panel_title(ds, layout, point: dict) -> str:
    parts = [point_label(ds, layout, n, v) for n, v in point.items() if v is not None]
    return "; ".join(parts) if parts else "all cases"


def _seed_legend(ax, seeds: list, kind: str, extra=()) -> None:
    """A key that tells the seeds apart (markers or line styles), with the mean's symbol and
    any reference lines (``extra``: (label, line style) pairs)."""
    from matplotlib.lines import Line2D

    handles = []
    if kind == "marker":
        label = "mean ± s.d. over seeds" if len(seeds) > 1 else "value"
        handles.append(Line2D([], [], color="k", marker="o", mfc="white", ls="-", label=label))
    for k, s in enumerate(seeds if len(seeds) > 1 else []):
        if kind == "marker":
            handles.append(
                Line2D(
                    [],
                    [],
                    color="grey",
                    ls="",
                    marker=SEED_MARKERS[k % 12],
                    ms=4,
                    label=f"seed {s}",
                )
            )
        else:
            handles.append(Line2D([], [], color="grey", ls=SEED_STYLES[k % 6], label=f"seed {s}"))
    for label, style in extra:
        handles.append(Line2D([], [], color="grey", ls=style, lw=0.9, label=label))
    if handles:
        # an artist of its own, not ax.legend: that would replace the legend already on these
        # axes (the colours'), which a one-panel figure draws on the same axes
        from matplotlib.legend import Legend

        leg = Legend(
            ax,
            handles,
            [h.get_label() for h in handles],
            fontsize=7,
            loc="lower right",
            title="key",
            title_fontsize=7,
            framealpha=0.8,
        )
        ax.add_artist(leg)


def sparse_from(t: np.ndarray) -> int:
    """The index of the last sample before a record's samples thin out: the first gap wider than
    1.5 times the first gaps' median (the end of the free-surface record of an auto run, which
    samples only its end-state checks after it); the last index where they never do."""
    gaps = np.diff(t)
    if gaps.size < 2:
        return t.size - 1
    wide = np.flatnonzero(gaps > 1.5 * np.median(gaps[: max(2, gaps.size // 4)]))
    return int(wide[0]) if wide.size else t.size - 1


def plot_histories(ds, layout, out, formats, plt) -> Figure:
    """Free-surface velocity histories: a panel per x and facet value, a colour per hue."""
    fig_doc = Figure(
        "free_surface_velocity",
        "Free-surface velocity (mean x-velocity of the rear row) against time since impact; "
        "one panel per "
        + (" and ".join(_pretty(n) for n in [layout.x, *layout.facets] if n) or "study")
        + (f", one colour per {_pretty(layout.hue)}" if layout.hue else "")
        + ", one line style per seed (each run drawn, nothing averaged). Where a run's samples "
        "thin out (after the free-surface record of an auto run: only its end-state checks) "
        "they are drawn as dots, joined thin.",
    )
    ok = ds["status"].values.astype(str) == "ok"
    panels = [{layout.x: v, **f} for v in levels(ds, layout.x) for f in facet_points(ds, layout)]
    panels = [p for p in panels if select(ds, ok, p).size]
    if len(panels) > MAX_PANELS:
        fig_doc.skipped = (
            f"{len(panels)} panels (more than {MAX_PANELS}); choose fewer with --x, --hue and "
            "--facet, or use open_study"
        )
        return fig_doc
    hues = levels(ds, layout.hue)
    colours = _colours(plt, len(hues))
    all_seeds = sorted(set(seeds_of(ds, np.flatnonzero(ok))))
    fig, axes = _grid(plt, len(panels))
    t = ds["time"].values * 1e9
    for ax, point in zip(axes, panels, strict=True):
        for colour, h in zip(colours, hues, strict=True):
            idx = select(ds, ok, point, {layout.hue: h})
            for k, i in enumerate(idx):
                s = seeds_of(ds, np.array([i]))[0]
                label = point_label(ds, layout, layout.hue, h) if layout.hue and k == 0 else None
                v = ds["free_surface_velocity"].isel(case=i).values
                own = np.isfinite(v)  # the case's own samples: the shared axis is NaN elsewhere
                tt, vv = t[own], v[own]
                j = sparse_from(tt)
                style = SEED_STYLES[all_seeds.index(s) % 6]
                ax.plot(tt[: j + 1], vv[: j + 1], color=colour, lw=1.0, ls=style, label=label)
                if j + 1 < tt.size:  # the settling's samples: a straight line would be no record
                    ax.plot(tt[j:], vv[j:], color=colour, lw=0.5, ls=style, marker=".", ms=3)
        ax.set_title(_panel_title(ds, layout, point), fontsize=9)
        ax.set_xlabel("time since impact (ns)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("free-surface velocity (m/s)")
    if layout.hue:
        axes[-1].legend(fontsize=7, title=_pretty(layout.hue), title_fontsize=7, loc="best")
    if layout.seeds and len(all_seeds) > 1:
        _seed_legend(axes[0], all_seeds, "line")
    fig.suptitle(_title(ds, "free-surface velocity"), fontsize=11)
    fig_doc.paths = _save(fig, out, fig_doc.name, formats, plt)
    return fig_doc


def plot_profiles(ds, layout, out, formats, plt) -> Figure:
    fig_doc = Figure(
        "damage_profile",
        "Broken / initial bonds per slab against depth below the impact face, at the end of "
        "each run; the line is the mean over seeds, the band the seeds' min to max; the dashed "
        "line is the severe-damage threshold (outputs.severe_damage) that defines damaged and "
        "shielded depth.",
    )
    if "damage_profile" not in ds or not np.isfinite(ds["damage_profile"].values).any():
        fig_doc.skipped = "no finished case has a damage profile"
        return fig_doc
    ok = ds["status"].values.astype(str) == "ok"
    panels = [{layout.x: v, **f} for v in levels(ds, layout.x) for f in facet_points(ds, layout)]
    panels = [p for p in panels if select(ds, ok, p).size]
    if len(panels) > MAX_PANELS:
        fig_doc.skipped = f"{len(panels)} panels (more than {MAX_PANELS}); choose --x/--facet"
        return fig_doc
    hues = levels(ds, layout.hue)
    colours = _colours(plt, len(hues), "plasma")
    fig, axes = _grid(plt, len(panels))
    profile = ds["damage_profile"].transpose("case", "slab").values
    depth = ds["slab_depth"].transpose("case", "slab").values
    threshold = per_case(ds, "severe_damage_threshold", 0.5)
    drawn_threshold = drawn_band = False
    for ax, point in zip(axes, panels, strict=True):
        for colour, h in zip(colours, hues, strict=True):
            idx = select(ds, ok, point, {layout.hue: h})
            if idx.size == 0:
                continue
            # the seeds of one point share a lattice, so their slabs line up
            with warnings.catch_warnings():  # slabs beyond a shorter sample: all NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                x = np.nanmean(depth[idx], axis=0) * 1e3
                mean = np.nanmean(profile[idx], axis=0)
            label = point_label(ds, layout, layout.hue, h) if layout.hue else ""
            if idx.size > 1:
                label += f" (mean of {idx.size} seeds)" if label else f"mean of {idx.size} seeds"
            ax.plot(x, mean, color=colour, label=label or "one run")
            if idx.size > 1:
                band = None if drawn_band else "min to max over seeds"
                drawn_band = True
                ax.fill_between(
                    x,
                    np.nanmin(profile[idx], 0),
                    np.nanmax(profile[idx], 0),
                    color=colour,
                    alpha=0.2,
                    lw=0,
                    label=band,
                )
        level = float(np.nanmedian(threshold[select(ds, ok, point)]))
        ax.axhline(
            level,
            color="grey",
            ls="--",
            lw=0.8,
            label=None if drawn_threshold else f"severe damage ({level:g})",
        )
        drawn_threshold = True
        ax.set_title(_panel_title(ds, layout, point), fontsize=9)
        ax.set_xlabel("depth below the impact face (mm)")
        ax.set_ylim(0, 1.02)
        ax.set_xlim(left=0)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("broken / initial bonds")
    axes[0].legend(fontsize=7, loc="best")
    note = "band: min to max over seeds" if layout.seeds else ""
    fig.suptitle(
        _title(ds, "damage profile at the end of the run") + (f" ({note})" if note else "")
    )
    fig_doc.paths = _save(fig, out, fig_doc.name, formats, plt)
    return fig_doc


def _scalar_panels(ds, layout, ax, values, scale, ok, facet, hues, colours, seeds, plt):
    """One scalar against x on one axes: per hue, mean ± std over seeds, each seed a marker."""
    xs_all = levels(ds, layout.x)
    numeric = not isinstance(xs_all[0], str)
    positions = {v: (float(v) * _scale(ds, layout.x)[0] if numeric else k)
                 for k, v in enumerate(xs_all)}  # fmt: skip
    span = (max(positions.values()) - min(positions.values())) or 1.0
    for j, (colour, h) in enumerate(zip(colours, hues, strict=True)):
        xs, mean, std = [], [], []
        for v in xs_all:
            idx = select(ds, ok, facet, {layout.x: v, layout.hue: h})
            vals = values[idx]
            finite = np.isfinite(vals)
            if not finite.any():
                continue
            xs.append(positions[v])
            mean.append(np.mean(vals[finite]) * scale)
            std.append(np.std(vals[finite], ddof=1) * scale if finite.sum() > 1 else 0.0)
            if layout.seeds:
                # each seed a little apart along x, so that equal values stay visible
                for i, val in zip(idx[finite], vals[finite], strict=True):
                    k = seeds.index(seeds_of(ds, np.array([i]))[0])
                    offset = ((j - (len(hues) - 1) / 2) * 0.015
                              + (k - (len(seeds) - 1) / 2) * 0.01) * span  # fmt: skip
                    ax.plot(
                        positions[v] + offset,
                        val * scale,
                        ls="",
                        ms=3.5,
                        alpha=0.8,
                        marker=SEED_MARKERS[k % 12],
                        color=colour,
                        zorder=3,
                    )
        if xs:
            label = point_label(ds, layout, layout.hue, h) if layout.hue else None
            ax.errorbar(
                xs,
                mean,
                yerr=std if layout.seeds else None,
                color=colour,
                marker="o",
                capsize=3,
                lw=1.2,
                label=label,
                ms=5,
                mfc="white",
            )
    # every panel spans every x value, so that panels line up and seeds' offsets stay small
    lo, hi = min(positions.values()), max(positions.values())
    ax.set_xlim(lo - 0.06 * span, hi + 0.06 * span)
    if not numeric:
        ax.set_xticks(list(positions.values()), [str(v) for v in xs_all])
    ax.set_xlabel(axis_label(ds, layout.x))
    ax.grid(alpha=0.3)


def _scalar_figure(ds, layout, out, formats, plt, name, quantities, what, text, key=()) -> Figure:
    fig_doc = Figure(name, text)
    if layout.x is None:
        fig_doc.skipped = (
            "the study sweeps no parameter but the seed, so there is nothing to plot these "
            "against; see the summary table"
        )
        return fig_doc
    ok = ds["status"].values.astype(str) == "ok"
    facets = [f for f in facet_points(ds, layout) if select(ds, ok, f).size]
    n = len(facets) * len(quantities)
    if n > MAX_PANELS:
        fig_doc.skipped = f"{n} panels (more than {MAX_PANELS}); choose --x, --hue and --facet"
        return fig_doc
    hues = levels(ds, layout.hue)
    colours = _colours(plt, len(hues))
    seeds = sorted(set(seeds_of(ds, np.flatnonzero(ok))))
    fig, axes = _grid(plt, n)
    k = 0
    for facet in facets:
        for qname, title, scale, ylabel, extra in quantities:
            ax = axes[k]
            k += 1
            values = qname(ds) if callable(qname) else per_case(ds, qname)
            _scalar_panels(ds, layout, ax, values, scale, ok, facet, hues, colours, seeds, plt)
            if extra:
                extra(ds, ax, ok, facet)
            head = title + (f"; {_panel_title(ds, layout, facet)}" if facet else "")
            ax.set_title(head, fontsize=9)
            ax.set_ylabel(ylabel)
            ax.set_ylim(bottom=0)
    if layout.hue:
        axes[0].legend(fontsize=7, title=_pretty(layout.hue), title_fontsize=7, loc="best")
    _seed_legend(axes[-1], seeds if layout.seeds else [], "marker", key)
    spread = "; mean ± standard deviation over seeds" if layout.seeds else ""
    fig.suptitle(_title(ds, what + spread), fontsize=11)
    fig_doc.paths = _save(fig, out, name, formats, plt)
    return fig_doc


def _sample_length_line(ds, ax, ok, facet) -> None:
    idx = select(ds, ok, facet)
    lengths = sorted(set(np.round(per_case(ds, "sample_length")[idx] * 1e3, 9)))
    for length in lengths:  # named in the figure's key, not in the colours' legend
        ax.axhline(length, color="grey", ls=":", lw=0.9)


def _no_severe_note(layout):
    """Runs with no severe damage have no shielded depth: counted in the panel, not drawn."""

    def note(ds, ax, ok, facet) -> None:
        _sample_length_line(ds, ax, ok, facet)
        severe = per_case(ds, "severe_fracture")
        idx = select(ds, ok, facet)
        none = idx[severe[idx] == 0]
        if none.size:
            at = sorted({_value_text(ds, layout.x, v) for v in ds[layout.x].values[none]})
            ax.text(
                0.02,
                0.02,
                f"no severe damage (no shielded depth): {none.size} of "
                f"{idx.size} runs, at {', '.join(at)}",
                transform=ax.transAxes,
                fontsize=7,
                color="firebrick",
                va="bottom",
                wrap=True,
            )

    return note


def plot_shielding(ds, layout, out, formats, plt) -> Figure:
    def shielded(d):
        values = per_case(d, "shielded_depth").copy()
        values[per_case(d, "severe_fracture") == 0] = np.nan
        return values

    return _scalar_figure(
        ds, layout, out, formats, plt, "shielding",
        [(shielded, "shielded depth", 1e3, "depth (mm)", _no_severe_note(layout)),
         ("damaged_depth", "damaged depth", 1e3, "depth (mm)", _sample_length_line)],
        "shielded and damaged depth",
        "Shielded depth (the run of slabs free of severe fracture ending at the rear face) and "
        "damaged depth (the run of severely damaged slabs from the impact face) against "
        f"{_pretty(layout.x or '-')}; a slab is severely damaged when its broken / initial "
        "bonds exceed outputs.severe_damage or a crack severs the sample across it (a severed "
        "slab counts whatever its damage); open circles and error bars: mean ± standard deviation "
        "over seeds, small markers: each seed; dotted: the sample length. Runs with no severe "
        "damage anywhere have no shielded depth and are counted in the panel, not drawn.",
        key=[("sample length", ":")],
    )  # fmt: skip


def plot_damage_fraction(ds, layout, out, formats, plt) -> Figure:
    return _scalar_figure(
        ds, layout, out, formats, plt, "damage_fraction",
        [(lambda d: final_value(d, "damage_fraction"), "final damage fraction", 1.0,
          "broken / initial bonds", None)],
        "final damage fraction",
        "Broken / initial bonds of the target at the end of each run against "
        f"{_pretty(layout.x or '-')}; open circles and error bars: mean ± standard deviation "
        "over seeds, small markers: each seed.",
    )  # fmt: skip


def default_case(ds) -> int:
    """The damage map's case: the finished case with the largest final damage fraction (the
    first in the study's order on a tie)."""
    ok = np.flatnonzero(ds["status"].values.astype(str) == "ok")
    fraction = final_value(ds, "damage_fraction")[ok]
    fraction = np.where(np.isfinite(fraction), fraction, -1.0)
    return int(ok[int(np.argmax(fraction))])


def plot_damage_map(case_file: Path, out: Path, formats, plt, study_name: str = "") -> Figure:
    from lsmstudy.run.dataset import open_dataset

    ds = open_dataset(case_file)
    cid = ds.attrs.get("case_id", case_file.stem)
    by_mode = "particle_shear_damage" in ds
    fig_doc = Figure(
        f"damage_map_{cid}",
        f"Case {cid}: every target particle at its rest position, coloured by its broken / "
        + (
            "initial bonds at the end of the run, by the mode they broke in (white: intact; "
            "towards red: broken in shear, the crushed zone; towards blue: in tension, spall; "
            "the holes are the voids)."
            if by_mode
            else "initial bonds at the end of the run (white: intact, black: every bond "
            "broken; the holes are the voids)."
        ),
    )
    if "particle_damage" not in ds:
        fig_doc.skipped = f"{case_file} has no per-particle damage"
        return fig_doc
    x = ds["particle_depth"].values * 1e3
    y = ds["particle_y"].values * 1e3
    dmg = ds["particle_damage"].values
    d = float(ds.attrs["case.sample.particle_diameter"]) * 1e3
    porosity = float(ds["measured_porosity"]) if "measured_porosity" in ds else float("nan")
    title = (
        f"{study_name + ': ' if study_name else ''}damage map of case {cid}\n"
        f"porosity {ds.attrs.get('case.voids.porosity', float('nan')):g} ({porosity:.3f} as "
        "built), "
        f"{float(ds.attrs.get('case.drive.velocity', float('nan'))):g} m/s, "
        f"seed {ds.attrs.get('case.seed', '?')}, d = {d * 1e3:g} um"
    )
    aspect = (np.ptp(y) + d) / max(np.ptp(x) + d, 1e-12)
    fig, ax = plt.subplots(figsize=(9, max(2.4, 9 * aspect + 1.2)))
    pts = (fig.get_figwidth() * 0.8 * 72 * d / max(np.ptp(x) + d, 1e-12)) ** 2
    if by_mode:
        from lsmstudy.analysis.maps import mode_colours, mode_legend

        rgb = mode_colours(ds["particle_shear_damage"].values, ds["particle_tensile_damage"].values)
        ax.scatter(x, y, c=rgb, s=pts, marker="h", lw=0)
    else:
        sc = ax.scatter(x, y, c=dmg, s=pts, marker="h", cmap="magma_r", vmin=0, vmax=1, lw=0)
    ax.set_aspect("equal")
    ax.set_xlabel("depth below the impact face at rest (mm)")
    ax.set_ylabel("y at rest (mm)")
    ax.set_title(title, fontsize=9)
    if by_mode:
        mode_legend(ax, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    else:
        from mpl_toolkits.axes_grid1 import make_axes_locatable

        cax = make_axes_locatable(ax).append_axes("right", size="2%", pad=0.1)
        fig.colorbar(sc, cax=cax, label="broken / initial bonds")
    fig_doc.paths = _save(fig, out, fig_doc.name, formats, plt, dpi=150)
    return fig_doc


# -- the whole report ---------------------------------------------------------------------
@dataclass
class Report:
    figures: list
    table: tuple
    index: Path
    layout: Layout

    @property
    def paths(self) -> list[Path]:
        return [p for f in self.figures for p in f.paths] + [self.index]


def make_report(
    study_nc: Path,
    case: str | None = None,
    out: Path | None = None,
    formats=("png",),
    x: str | None = None,
    hue: str | None = None,
    facet: str | None = None,
) -> Report:
    """Write the figures and ``report.md`` (into ``out``, default next to ``study.nc``)."""
    study_nc = Path(study_nc)
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        given = f" {bad[0]}" if bad else " (none given)"
        raise ReportError(f"--format{given}: give one or more of {', '.join(FORMATS)}")
    ds = load(study_nc)
    status = ds["status"].values.astype(str)
    if not np.any(status == "ok"):
        failed = int(np.sum(status == "failed"))
        raise ReportError(
            f"{study_nc}: no finished case to plot ({failed} of {status.size} failed; "
            "'lsmstudy status' shows why)"
        )
    layout = choose_layout(ds, x, hue, facet)
    out = Path(out) if out is not None else study_nc.parent
    out.mkdir(parents=True, exist_ok=True)
    plt = _plt()
    figures = [
        plot_histories(ds, layout, out, formats, plt),
        plot_profiles(ds, layout, out, formats, plt),
        plot_shielding(ds, layout, out, formats, plt),
        plot_damage_fraction(ds, layout, out, formats, plt),
    ]
    ids = [str(c) for c in ds["case_id"].values]
    if case is None:
        cid = ids[default_case(ds)]
        how = "the finished case with the largest final damage fraction"
    else:
        matches = [c for c in ids if c.startswith(case)]
        if len(matches) != 1:
            raise ReportError(f"--case {case!r} matches {len(matches)} cases of this study")
        cid = matches[0]
        how = "chosen with --case"
        if status[ids.index(cid)] != "ok":
            raise ReportError(f"--case {case}: case {cid} is {status[ids.index(cid)]}")
    case_file = study_nc.parent / ds.attrs.get("cases_dir", "cases") / f"{cid}.nc"
    if case_file.exists():
        fig = plot_damage_map(case_file, out, formats, plt, ds.attrs.get("study_name", ""))
        fig.text += f" The case is {how}."
    else:
        fig = Figure(f"damage_map_{cid}", "", skipped=f"case {cid} has no result file")
    figures.append(fig)
    table = summary(ds, layout)
    index = out / "report.md"
    _write_index(ds, study_nc, index, figures, table, layout)
    return Report(figures, table, index, layout)


def _write_index(ds, study_nc, index, figures, table, layout) -> None:
    from lsmstudy.run.files import atomic_text

    name = ds.attrs.get("study_name", "study")
    status = ds["status"].values.astype(str)
    counts = ", ".join(f"{np.sum(status == s)} {s}" for s in ("ok", "failed", "missing"))
    lines = [
        f"# Study {name}",
        "",
        f"From `{study_nc}` (study file `{ds.attrs.get('study_path', '?')}`, digest "
        f"`{ds.attrs.get('study_digest', '?')}`); {status.size} cases: {counts}.",
        f"Layout: x = {layout.x or '-'}, colour = {layout.hue or '-'}, panels = "
        f"{', '.join(layout.facets) or '-'}; seeds are shown one by one and as mean ± spread.",
        "",
        "## Figures",
        "",
    ]
    for f in figures:
        if f.skipped:
            lines.append(f"- **{f.name}**: not drawn: {f.skipped}.")
        else:
            files = ", ".join(f"[{p.name}]({p.name})" for p in f.paths)
            lines.append(f"- **{f.name}** ({files}): {f.text}")
    lines += ["", "## Summary per swept point", "", format_table(*table, markdown=True), "",
              SUMMARY_NOTE + ".", ""]  # fmt: skip
    atomic_text(index, "\n".join(lines))
