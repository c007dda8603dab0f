"""F5: shielded depth against porosity and impact velocity."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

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


def figure_shielding(runs: Runs, out: Path, plt):
    por = runs.values("porosity")
    vel = runs.values("velocity")
    seeds = runs.values("seed")
    colours = colour_scale(plt, len(vel), "inferno")
    length = float(runs.items[0][1].sample_length)
    fig, (ax, mp) = plt.subplots(
        1, 2, figsize=(10.0, 3.9), gridspec_kw={"width_ratios": [1.25, 1]}, layout="constrained"
    )
    grid = np.full((len(vel), len(por)), np.nan)
    none = np.zeros((len(vel), len(por)), bool)
    numbers = {}
    for j, v in enumerate(vel):
        means = []
        for i, p in enumerate(por):
            found = runs.select(porosity=p, velocity=v)
            vals = [float(ds.shielded_depth) / length for _, ds in found]
            sev = [int(ds.severe_fracture) for _, ds in found]
            for k, ds_seed in enumerate(found):
                s_i = seeds.index(ds_seed[0]["seed"])
                x = p + (s_i - (len(seeds) - 1) / 2) * 0.004 + (j - (len(vel) - 1) / 2) * 0.002
                ax.plot(
                    x,
                    np.nan_to_num(vals[k], nan=-0.04),
                    color=colours[j],
                    ls="",
                    marker=seed_marker(s_i),
                    ms=3.5,
                    mfc="none" if sev[k] == 0 else None,
                )
            m, sd = _mean_sd(vals)
            means.append(m)
            grid[j, i] = m
            none[j, i] = not any(sev)
            numbers[f"v{v:g}_p{p:g}"] = {
                "shielded_over_L": vals,
                "severe_fracture": sev,
                "mean": m,
                "sd": sd,
            }
        ax.plot(por, np.array(means), color=colours[j], lw=1.3, label=f"{v:g} m/s")
    ax.axhline(-0.04, color="lightgrey", lw=6, zorder=0)
    ax.text(0.005, -0.04, "no severe fracture (NaN)", fontsize=6.5, va="center")
    ax.set_xlabel("porosity")
    ax.set_ylabel("shielded depth / L at the end")
    top = np.nanmax([x for n in numbers.values() for x in n["shielded_over_L"]] + [0.2])
    ax.set_ylim(-0.07, 1.12 * top)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", title="impact velocity")
    ax.set_title("markers: seeds (shapes), line: mean")
    im = mp.imshow(
        grid,
        origin="lower",
        aspect="auto",
        cmap="Greens",
        vmin=0,
        vmax=max(0.3, float(np.nanmax(grid)) if np.isfinite(grid).any() else 0.3),
    )
    for j in range(len(vel)):
        for i in range(len(por)):
            text = "none\nsevere" if none[j, i] else f"{grid[j, i]:.2f}"
            dark = np.isfinite(grid[j, i]) and grid[j, i] > 0.6 * im.norm.vmax
            mp.text(
                i, j, text, ha="center", va="center", fontsize=7, color="white" if dark else "black"
            )
    mp.set_xticks(range(len(por)), [_pct(p) for p in por])
    mp.set_yticks(range(len(vel)), [f"{v:g}" for v in vel])
    mp.set_xlabel("porosity")
    mp.set_ylabel("impact velocity (m/s)")
    mp.set_title("mean shielded depth / L over seeds")
    fig.colorbar(im, ax=mp, label="shielded depth / L")
    fig.suptitle(f"F5 where shielding happens\n{runs.scene()}", fontsize=9)
    path = _save(fig, out, "F5_shielding_control", plt)
    claims = []
    for v in vel:
        dense = numbers.get(f"v{v:g}_p0", {}).get("mean", math.nan)
        best = max(
            ((numbers[f"v{v:g}_p{p:g}"]["mean"], p) for p in por if p > 0),
            key=lambda mp_: np.nan_to_num(mp_[0], nan=-1),
        )
        if np.isfinite(dense) and np.isfinite(best[0]):
            claims.append(
                Claim(
                    f"{v:g} m/s: some porosity shields more of the sample than none does",
                    bool(best[0] > dense + 0.05),
                    f"dense {dense:.3f} L, best porosity {_pct(best[1])} {best[0]:.3f} L",
                )
            )
    caption = (
        "Left: shielded depth / L at the end against porosity, a colour per impact "
        "velocity (markers: seeds; open markers at the bottom: no severe fracture "
        "anywhere, so no shielding to measure). Right: the mean over seeds on the "
        "porosity x velocity grid."
    )
    return Drawn("F5", str(path), caption, claims, numbers)


def figure_shielding_convergence(runs: Runs, out: Path, plt):
    """F5's map at two resolutions under the strength rule (studies/paper/shielding-converge):
    the shielded and the compressive damaged depth against porosity, a colour per velocity, a
    line style per d; the claim: each point's seed mean at the finer d within the larger of
    0.05 L and two standard errors of the coarser one."""
    ds_values = sorted(runs.values("d"), reverse=True)
    if len(ds_values) < 2:
        return None
    por = runs.values("porosity")
    vel = runs.values("velocity")
    colours = colour_scale(plt, len(vel), "inferno")
    length = float(runs.items[0][1].sample_length)
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 3.8), layout="constrained")
    numbers, claims = {}, []
    styles = ("-", "--", ":")
    for a, (name, label) in enumerate(
        (
            ("shielded_depth", "shielded depth / L"),
            ("compressive_damaged_depth", "crushed depth / L"),
        )
    ):
        ax = axes[a]
        for j, v in enumerate(vel):
            for k, d in enumerate(ds_values):
                m_, e_ = [], []
                for p in por:
                    vals = [
                        float(ds[name]) / length
                        for _, ds in runs.select(porosity=p, velocity=v, d=d)
                    ]
                    m, sd = _mean_sd(vals)
                    n = sum(np.isfinite(vals))
                    m_.append(m)
                    e_.append(sd / math.sqrt(n) if n > 1 else math.nan)
                    numbers[f"{name}_v{v:g}_p{p:g}_d{d * 1e6:g}um"] = {
                        "values": vals,
                        "mean": m,
                        "sd": sd,
                        "n": n,
                    }
                ax.errorbar(
                    np.array(por) + (k - 0.5) * 0.004, m_, yerr=e_, color=colours[j],
                    ls=styles[k % 3], marker="o", ms=3, capsize=2,
                    label=f"{v:g} m/s, d {d * 1e6:g} um",
                )  # fmt: skip
        ax.set_xlabel("porosity")
        ax.set_ylabel(f"{label} (mean over seeds, standard error)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6.5, loc="best")
    coarse, fine = ds_values[0], ds_values[-1]
    for v in vel:
        for p in por:
            a = numbers[f"shielded_depth_v{v:g}_p{p:g}_d{coarse * 1e6:g}um"]
            b = numbers[f"shielded_depth_v{v:g}_p{p:g}_d{fine * 1e6:g}um"]
            if not (np.isfinite(a["mean"]) and np.isfinite(b["mean"])):
                continue
            se = math.hypot(
                a["sd"] / math.sqrt(max(a["n"], 1)), b["sd"] / math.sqrt(max(b["n"], 1))
            )
            tol = max(0.05, 2 * se)
            claims.append(
                Claim(
                    f"{v:g} m/s, porosity {_pct(p)}: the shielded depth at d {fine * 1e6:g} um "
                    f"is that at d {coarse * 1e6:g} um (within max(0.05 L, 2 standard errors))",
                    bool(abs(b["mean"] - a["mean"]) <= tol),
                    f"{a['mean']:.3f} L against {b['mean']:.3f} L (tolerance {tol:.3f} L)",
                )
            )
    fig.suptitle(
        "F5 converged? the shielding map at two resolutions, strength rule (failure strains "
        f"held)\n{runs.scene()}",
        fontsize=9,
    )
    path = _save(fig, out, "F5_convergence", plt)
    caption = (
        "The shielded depth (left) and the compressive (shear-mode, crushed) damaged depth "
        "(right) against porosity at two particle diameters under the strength rule "
        "(fracture.reference_diameter = 10 um), a colour per velocity, solid the coarser and "
        "dashed the finer lattice; points are seed means with their standard errors."
    )
    return Drawn("F5-converge", str(path), caption, claims, numbers)
