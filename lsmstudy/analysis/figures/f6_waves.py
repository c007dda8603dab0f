"""F6: the x-t diagram and the waves' speeds."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lsmstudy.analysis.figures.measures import wave_fronts
from lsmstudy.analysis.figures.runs import (
    Claim,
    Drawn,
    Runs,
    _mean_sd,
    _ns,
    _pct,
    _save,
    seed_marker,
)
from lsmstudy.analysis.plotting import colours as colour_scale


def figure_waves(runs: Runs, out: Path, plt):
    por = runs.values("porosity")
    vel = runs.values("velocity")
    seeds = runs.values("seed")
    p_show = 0.1 if 0.1 in por else por[-1]
    v_show = vel[-1]
    ds = runs.one(porosity=p_show, velocity=v_show, seed=seeds[0])
    fig, axes = plt.subplots(
        1, 2, figsize=(10.5, 4.0), gridspec_kw={"width_ratios": [1.2, 1]}, layout="constrained"
    )
    _xt_panel(fig, axes[0], ds, f"x-t: porosity {_pct(p_show)}, {v_show:g} m/s, seed {seeds[0]}")
    ax = axes[1]
    colours = colour_scale(plt, len(vel), "inferno")
    numbers = {}
    for j, v in enumerate(vel):
        means, el_means = [], []
        for p in por:
            vals, el_vals = [], []
            for _, d in runs.select(porosity=p, velocity=v):
                f = wave_fronts(d)
                vals.append(f["deformation_speed"])
                el_vals.append(f["elastic_speed"])
                numbers.setdefault(f"v{v:g}_p{p:g}", {"deformation": [], "elastic": []})
                numbers[f"v{v:g}_p{p:g}"]["deformation"].append(f["deformation_speed"])
                numbers[f"v{v:g}_p{p:g}"]["elastic"].append(f["elastic_speed"])
            for s_i, val in enumerate(vals):
                ax.plot(
                    p + (j - 1.5) * 0.002,
                    val / 1e3,
                    color=colours[j],
                    ls="",
                    marker=seed_marker(s_i),
                    ms=3.5,
                )
            means.append(_mean_sd(vals)[0])
            el_means.append(_mean_sd(el_vals)[0])
        ax.plot(por, np.array(means) / 1e3, color=colours[j], lw=1.2, label=f"{v:g} m/s")
        ax.plot(por, np.array(el_means) / 1e3, color=colours[j], lw=0.8, ls="--")
    el = [x for n in numbers.values() for x in n["elastic"]]
    ax.axhline(
        float(ds.longitudinal_wave_speed) / 1e3,
        color="grey",
        ls=":",
        lw=0.8,
        label="c_L of the dense lattice",
    )
    ax.plot([], [], color="grey", lw=0.8, ls="--", label="elastic front (mean over seeds)")
    ax.set_xlabel("porosity")
    ax.set_ylabel("wave speed (km/s)")
    ax.set_title("solid: deformation wave (fit over depth <= 0.4 L, markers: seeds)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", title="impact velocity", ncol=2)
    fig.suptitle(f"F6 elastic and deformation waves\n{runs.scene()}", fontsize=9)
    path = _save(fig, out, "F6_waves", plt)
    claims = _claims(numbers, vel, por)
    numbers["elastic_all"] = el
    caption = (
        "Left: probe x-velocity over depth and time in one porous case, with each "
        "probe's elastic and deformation arrivals and the fitted fronts. Right: the "
        "deformation-wave speed against porosity, a colour per impact velocity, markers "
        "the seeds."
    )
    return Drawn("F6", str(path), caption, claims, numbers)


def _xt_panel(fig, ax, ds, title: str) -> None:
    """One case's probe x-velocity over depth and time, with each probe's elastic and
    deformation arrivals and the fronts fitted through them."""
    fronts = wave_fronts(ds)
    length = float(ds.sample_length)
    t = _ns(ds.time.values)
    t_max = 3.0 * length / float(ds.longitudinal_wave_speed) * 1e9
    keep = t <= t_max
    mesh = ax.pcolormesh(
        t[keep],
        ds.probe.values * 1e3,
        ds.probe_velocity.values[:, keep],
        shading="nearest",
        cmap="viridis",
        rasterized=True,
    )
    fig.colorbar(mesh, ax=ax, label="probe x-velocity (m/s)")
    ax.plot(_ns(fronts["elastic"]), fronts["depth"] * 1e3, "w.", ms=4, label="elastic arrival")
    ax.plot(
        _ns(fronts["deformation"]), fronts["depth"] * 1e3, "r.", ms=4, label="deformation arrival"
    )
    for key, colour, name in (
        ("elastic_speed", "w", "elastic"),
        ("deformation_speed", "r", "deformation"),
    ):
        c = fronts[key]
        arr = fronts["elastic" if name == "elastic" else "deformation"]
        near = fronts["depth"] <= (1.0 if name == "elastic" else 0.4) * length
        ok = near & np.isfinite(arr)
        if np.isfinite(c) and ok.sum() >= 3:
            b = np.polyfit(arr[ok], fronts["depth"][ok], 1)
            tt = np.linspace(arr[ok].min(), arr[ok].max(), 10)
            ax.plot(
                _ns(tt),
                np.polyval(b, tt) * 1e3,
                color=colour,
                lw=1,
                label=f"{name} fit: {c / 1e3:.2f} km/s",
            )
    ax.set_xlim(0, t_max)
    ax.set_xlabel("time since impact (ns)")
    ax.set_ylabel("probe depth (mm)")
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=6.5, framealpha=0.7)


def _claims(numbers: dict, vel: list, por: list) -> list:
    """The seed means of the front speeds (written into ``numbers``), and the claim at the
    fastest impact: the deformation wave of each porosity slower than its elastic wave."""
    claims = []
    for v in vel:
        d0 = _mean_sd(numbers.get(f"v{v:g}_p0", {}).get("deformation", []))[0]
        for p in por:
            if p == 0:
                continue
            n = numbers.get(f"v{v:g}_p{p:g}")
            if not n:
                continue
            cd, _ = _mean_sd(n["deformation"])
            ce, _ = _mean_sd(n["elastic"])
            n["deformation_mean"], n["elastic_mean"] = cd, ce
            if v == vel[-1]:
                claims.append(
                    Claim(
                        f"porosity {_pct(p)}, {v:g} m/s: the deformation wave is slower than the "
                        "elastic wave",
                        bool(cd < 0.9 * ce) if np.isfinite(cd) and np.isfinite(ce) else None,
                        f"deformation {cd / 1e3:.2f} km/s, elastic {ce / 1e3:.2f} km/s "
                        f"(dense deformation {d0 / 1e3:.2f} km/s)",
                    )
                )
    return claims
