"""F7: the elastic precursor (HEL) against porosity."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lsmstudy.analysis.figures.measures import (
    LIMIT_SPREAD,
    elastic_limit,
    precursor,
    shear_failure_stress,
)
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

# Ahrens, Gust and Royce, J. Appl. Phys. 39 (1968): Hugoniot elastic limit of alumina
AHRENS_1968 = ((0.0, 11.2e9, 1.3e9), (0.04, 8.3e9, 0.5e9))  # (porosity, HEL, +-), Pa


def measure_hel(runs: Runs) -> dict:
    """Every case's precursor, the elastic limit per porosity and the claims: ``numbers`` and
    ``claims`` as figures.json holds them, and what :func:`draw_hel` draws (``points`` per
    velocity: (measured porosity, Pa, marker, two waves) of each non-elastic record; ``lines``
    per velocity: (porosities, mean Pa over seeds, count of elastic records))."""
    por = runs.values("porosity")
    vel = runs.values("velocity")
    seeds = runs.values("seed")
    numbers = {}
    stress = {p: {} for p in por}
    points, lines = {}, {}
    for v in vel:
        xs, ys, pts = [], [], []
        for p in por:
            vals = []
            for k, d in runs.select(porosity=p, velocity=v):
                pre = precursor(d)
                vals.append(pre["hel"])
                numbers.setdefault(f"v{v:g}_p{p:g}", []).append(
                    {
                        "seed": k["seed"],
                        "precursor_gpa": pre["hel"] / 1e9,
                        "precursor_m_s": pre["level"],
                        "why": pre["why"],
                        "porosity": float(d.measured_porosity),
                    }
                )
                if np.isfinite(pre["hel"]):
                    marker = seed_marker(seeds.index(k["seed"]))
                    pts.append((float(d.measured_porosity), pre["hel"], marker, pre["two_wave"]))
            stress[p][v] = vals
            xs.append(p)
            ys.append(_mean_sd(vals)[0])
        n_el = sum(
            not np.isfinite(e["precursor_gpa"])
            for k, es in numbers.items()
            if k.startswith(f"v{v:g}_")
            for e in es
        )
        points[v], lines[v] = pts, (xs, ys, n_el)
    limits = {p: elastic_limit(stress[p]) for p in por}
    have = [p for p in por if np.isfinite(limits[p])]
    sp_eps = shear_failure_stress(runs.items[0][1])
    top = max(
        [sp_eps / 1e9, 12.5]
        + [
            e["precursor_gpa"]
            for es in numbers.values()
            for e in es
            if np.isfinite(e["precursor_gpa"])
        ]
    )
    claims = []
    for p in por:
        means = {v: _mean_sd(x)[0] / 1e9 for v, x in stress[p].items()}
        claims.append(
            Claim(
                f"porosity {_pct(p)}: the precursor is an elastic limit (the same stress at "
                "every impact velocity that exceeds it)",
                bool(np.isfinite(limits[p])),
                "precursor "
                + ", ".join(f"{m:.2f} GPa at {v:g} m/s" for v, m in means.items())
                + (f"; HEL {limits[p] / 1e9:.2f} GPa" if np.isfinite(limits[p]) else ""),
            )
        )
    v_top = vel[-1]
    top_means = [_mean_sd(stress[p][v_top])[0] for p in por]
    ok = [m for m in top_means if np.isfinite(m)]
    claims.append(
        Claim(
            f"the precursor stress falls with porosity (at {v_top:g} m/s)",
            bool(len(ok) >= 2 and all(a > b for a, b in zip(ok, ok[1:], strict=False))),
            ", ".join(
                f"{m / 1e9:.2f} GPa at {_pct(p)}" for p, m in zip(por, top_means, strict=True)
            ),
        )
    )
    if len(have) >= 2:
        falls = all(limits[a] > limits[b] for a, b in zip(have, have[1:], strict=False))
        claims.append(
            Claim(
                "the HEL falls with porosity (Ahrens 1968: 11.2 GPa dense, 8.3 GPa at 4 %)",
                bool(falls),
                ", ".join(f"{limits[p] / 1e9:.2f} GPa at {_pct(p)}" for p in have),
            )
        )
    numbers["hel_gpa"] = {f"p{p:g}": limits[p] / 1e9 for p in por}
    return {
        "velocities": vel,
        "points": points,
        "lines": lines,
        "limits": {p: limits[p] for p in have},
        "shear_failure": sp_eps,
        "top_gpa": top,
        "numbers": numbers,
        "claims": claims,
    }


def draw_hel(m: dict, scene: str, out: Path, plt) -> Path:
    """F7 from :func:`measure_hel`."""
    vel = m["velocities"]
    colours = colour_scale(plt, len(vel), "inferno")
    fig, ax = plt.subplots(figsize=(6.8, 4.4), layout="constrained")
    for j, v in enumerate(vel):
        for x, hel, marker, two_wave in m["points"][v]:
            ax.plot(
                x,
                hel / 1e9,
                color=colours[j],
                ls="",
                marker=marker,
                ms=4,
                mfc=None if two_wave else "white",
            )
        xs, ys, n_el = m["lines"][v]
        extra = f" ({n_el} records elastic)" if n_el else ""
        ax.plot(xs, np.array(ys) / 1e9, color=colours[j], lw=1.0, label=f"{v:g} m/s{extra}")
    limits = m["limits"]
    ax.plot(
        list(limits),
        [hel / 1e9 for hel in limits.values()],
        "kD",
        ms=7,
        mfc="none",
        mew=1.5,
        label=f"HEL: precursor the same at every drive (within {LIMIT_SPREAD:g}x)",
    )
    for p, hel, err in AHRENS_1968:
        ax.errorbar(
            p,
            hel / 1e9,
            yerr=err / 1e9,
            color="C0",
            marker="*",
            ms=11,
            capsize=3,
            ls="",
            label="Ahrens, Gust and Royce 1968 (alumina)" if p == 0 else None,
        )
    sp_eps = m["shear_failure"]
    ax.axhline(
        sp_eps / 1e9,
        color="grey",
        ls=":",
        lw=0.9,
        label=f"lattice shear failure in uniaxial strain ({sp_eps / 1e9:.1f} GPa)",
    )
    ax.set_ylim(0, 1.05 * m["top_gpa"])
    ax.set_xlabel("porosity (measured)")
    ax.set_ylabel("precursor stress rho_0 U_e u_fs / 2 (GPa)")
    ax.grid(alpha=0.3)
    ax.legend(
        loc="upper right", fontsize=7, title="impact velocity (filled: two waves)", title_fontsize=7
    )
    ax.set_title(f"F7 elastic precursor (HEL) against porosity\n{scene}", fontsize=8)
    return _save(fig, out, "F7_hel", plt)


CAPTION = (
    "The stress of the elastic precursor at the free surface (rho_0 U_e u_fs / 2 at the "
    "precursor level; filled markers where the rise holds two waves, open where it is one "
    "front) against measured porosity, a colour per impact velocity, markers the seeds; "
    "diamonds: the HEL where the precursor is the same at every drive; beside Ahrens, Gust "
    "and Royce (1968) and the lattice's shear-failure stress."
)


def figure_hel(runs: Runs, out: Path, plt):
    m = measure_hel(runs)
    path = draw_hel(m, runs.scene(), out, plt)
    return Drawn("F7", str(path), CAPTION, m["claims"], m["numbers"])
