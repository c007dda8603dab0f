"""F3: void collapse against depth."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lsmstudy.analysis.figures.measures import share_in, void_states_by_depth
from lsmstudy.analysis.figures.runs import (
    Claim,
    Drawn,
    Runs,
    _mean_sd,
    _pct,
    _save,
    seed_marker,
)
from lsmstudy.analysis.plotting import colours as colour_scale


def figure_voids(runs: Runs, out: Path, plt, velocities: Sequence[float] | None = None):
    vel = list(velocities or runs.values("velocity"))
    por = [p for p in runs.values("porosity") if p > 0]
    seeds = runs.values("seed")
    colours = colour_scale(plt, len(por), "plasma")
    fig, axes = plt.subplots(
        1,
        len(vel),
        figsize=(3.3 * len(vel) + 0.6, 3.5),
        sharey=True,
        squeeze=False,
        layout="constrained",
    )
    numbers = {}
    ds0 = runs.items[0][1]
    length = float(ds0.sample_length)
    n_bins = 8
    for j, v in enumerate(vel):
        ax = axes[0, j]
        for i, p in enumerate(por):
            per_seed, per_seed_intact = [], []
            for s_i, s in enumerate(seeds):
                ds = runs.one(porosity=p, velocity=v, seed=s)
                if ds is None or "void_state" not in ds:
                    continue
                x, coll, intact, _ = void_states_by_depth(
                    ds.void_depth.values, ds.void_state.values, length, n_bins
                )
                per_seed.append(coll)
                per_seed_intact.append(intact)
                ax.plot(
                    x / length,
                    coll,
                    color=colours[i],
                    lw=0.6,
                    alpha=0.6,
                    ls="",
                    marker=seed_marker(s_i),
                    ms=2.5,
                )
            if not per_seed:
                continue
            arr = np.array(per_seed)
            mean = np.nanmean(arr, axis=0)
            ax.plot(x / length, mean, color=colours[i], lw=1.5, label=f"porosity {_pct(p)}")
            ax.plot(
                x / length,
                np.nanmean(np.array(per_seed_intact), 0),
                color=colours[i],
                lw=0.9,
                ls=":",
            )
            if arr.shape[0] > 1:
                ax.fill_between(
                    x / length,
                    np.nanmin(arr, 0),
                    np.nanmax(arr, 0),
                    color=colours[i],
                    alpha=0.15,
                    lw=0,
                )
            near = [
                share_in(ds, 0.0, 0.25 * length) for _, ds in runs.select(porosity=p, velocity=v)
            ]
            far = [
                share_in(ds, 0.5 * length, length) for _, ds in runs.select(porosity=p, velocity=v)
            ]
            far_intact = [
                share_in(ds, 0.5 * length, length, state=0)
                for _, ds in runs.select(porosity=p, velocity=v)
            ]
            numbers[f"v{v:g}_p{p:g}"] = {
                "near_quarter_collapsed": near,
                "far_half_collapsed": far,
                "far_half_intact": far_intact,
            }
        ax.set_title(f"impact velocity {v:g} m/s")
        ax.set_xlabel("void depth / L")
        ax.set_xlim(0, 1)
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("share of the voids at that depth")
    axes[0, 0].legend(loc="lower left")
    if len(seeds) > 1:
        _seed_legend(axes[0, -1], seeds)
    fig.suptitle(
        f"F3 void collapse against depth ({n_bins} bins of L/{n_bins})\n{runs.scene()}", fontsize=9
    )
    path = _save(fig, out, "F3_void_collapse", plt)
    claims = _claims(numbers, vel, por)
    caption = (
        "Share of the voids at each depth (8 bins) that collapsed (area below half), by "
        "porosity; markers: seeds, line: their mean, band: their range; dotted: the share "
        "still intact (no broken bond on the rim); a panel per impact velocity."
    )
    return Drawn("F3", str(path), caption, claims, numbers)


def _seed_legend(ax, seeds) -> None:
    """The seeds' markers and what the lines mean, as one legend."""
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color="grey", ls="", marker=seed_marker(k), ms=3, label=f"seed {s}")
        for k, s in enumerate(seeds)
    ]
    handles.append(Line2D([], [], color="grey", lw=1.5, label="collapsed: mean (band: range)"))
    handles.append(Line2D([], [], color="grey", lw=0.9, ls=":", label="intact (uncracked): mean"))
    ax.legend(handles=handles, loc="lower left")


def _claims(numbers: dict, vel: list, por: list) -> list:
    """The seed means of the collapsed shares (written into ``numbers``), and the claim at
    600 m/s (or the fastest impact): near the face collapsed, many in the far half not."""
    for n in numbers.values():
        near, _ = _mean_sd(n["near_quarter_collapsed"])
        far, _ = _mean_sd(n["far_half_collapsed"])
        n["near_mean"], n["far_mean"] = near, far
    v_paper = 600.0 if 600.0 in vel else vel[-1]
    claims = []
    for p in por:
        n = numbers.get(f"v{v_paper:g}_p{p:g}")
        if not n:
            continue
        claims.append(
            Claim(
                f"{v_paper:g} m/s, porosity {_pct(p)}: the voids near the impact face collapse, "
                "many in the far half do not",
                bool(n["near_mean"] >= 0.8 and n["far_mean"] < n["near_mean"] - 0.3),
                f"collapsed: first quarter {n['near_mean']:.2f}, far half {n['far_mean']:.2f} "
                f"(mean of {len(n['near_quarter_collapsed'])} seeds)",
            )
        )
    return claims
