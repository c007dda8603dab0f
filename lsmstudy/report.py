"""Summary plots of a study (PNG, next to its results).

- ``free_surface_velocity.png``: free-surface velocity histories, one panel per porosity,
  one colour per impact velocity (each seed a thin line);
- ``damage_profile.png``: damage against depth, one panel per impact velocity, one line per
  porosity (mean over seeds, band: min to max);
- ``shielding.png``: ``shielded_depth`` and ``damaged_depth`` against porosity, one line per
  velocity (mean and standard deviation over seeds);
- ``damage_fraction.png``: final damage fraction against impact velocity, one line per
  porosity;
- ``damage_map_<id>.png``: the final damage of every particle of one case at its rest position.

Parameters a study does not sweep are taken as one value; a plot needs finished cases.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

PAPER = ("porosity", "impact_velocity", "seed", "void_diameter")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _values(ds, name):
    if name in ds.coords:
        return np.unique(ds[name].values)
    return np.array([np.nan])


def _select(ds, **kw):
    """Cases (indices along ``case``) matching the given coordinate values (NaN: any)."""
    mask = ds["status"].values == "ok"
    for name, value in kw.items():
        if name in ds.coords and value == value:
            mask &= np.isclose(ds[name].values.astype(float), float(value))
    return np.flatnonzero(mask)


def _label(name, value):
    if value != value:
        return "all"
    if name == "porosity":
        return f"porosity {value:g}"
    if name == "impact_velocity":
        return f"{value:g} m/s"
    return f"{name} {value:g}"


def _panel_row(plt, n: int):
    """A row of n panels sharing the y axis: (figure, list of axes)."""
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.6), sharey=True, squeeze=False)
    return fig, list(axes[0])


def _save(fig, path: Path, plt, dpi: int = 120) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_free_surface(ds, out: Path, plt) -> Path:
    porosities = _values(ds, "porosity")
    velocities = _values(ds, "impact_velocity")
    fig, axes = _panel_row(plt, len(porosities))
    colours = plt.cm.viridis(np.linspace(0, 0.85, len(velocities)))
    t = ds["time"].values * 1e9
    for ax, p in zip(axes, porosities, strict=True):
        for colour, v in zip(colours, velocities, strict=True):
            for k, i in enumerate(_select(ds, porosity=p, impact_velocity=v)):
                fsv = ds["free_surface_velocity"].isel(case=i).values
                ax.plot(
                    t,
                    fsv,
                    color=colour,
                    lw=1.0,
                    label=_label("impact_velocity", v) if k == 0 else None,
                )
        ax.set_title(_label("porosity", p))
        ax.set_xlabel("time since impact (ns)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("free-surface velocity (m/s)")
    axes[-1].legend(title="impact velocity", fontsize=8)
    return _save(fig, out / "free_surface_velocity.png", plt)


def plot_damage_profiles(ds, out: Path, plt) -> Path:
    porosities = _values(ds, "porosity")
    velocities = _values(ds, "impact_velocity")
    fig, axes = _panel_row(plt, len(velocities))
    colours = plt.cm.plasma(np.linspace(0, 0.8, len(porosities)))
    depth = ds["depth"].values * 1e3
    for ax, v in zip(axes, velocities, strict=True):
        for colour, p in zip(colours, porosities, strict=True):
            sel = _select(ds, porosity=p, impact_velocity=v)
            if sel.size == 0:
                continue
            prof = ds["damage_profile"].isel(case=sel).values
            ax.plot(depth, np.nanmean(prof, axis=0), color=colour, label=_label("porosity", p))
            if sel.size > 1:
                ax.fill_between(
                    depth, np.nanmin(prof, 0), np.nanmax(prof, 0), color=colour, alpha=0.2
                )
        severe = ds.attrs.get("severe_damage", 0.5)
        ax.axhline(severe, color="grey", ls="--", lw=0.8)
        ax.set_title(_label("impact_velocity", v))
        ax.set_xlabel("depth below the impact face (mm)")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("broken / initial bonds")
    axes[-1].legend(fontsize=8)
    return _save(fig, out / "damage_profile.png", plt)


def plot_shielding(ds, out: Path, plt) -> Path:
    porosities = _values(ds, "porosity")
    velocities = _values(ds, "impact_velocity")
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    colours = plt.cm.viridis(np.linspace(0, 0.85, len(velocities)))
    length = float(np.nanmax(ds["sample_length"].values)) * 1e3
    for ax, name, title in (
        (axes[0], "shielded_depth", "shielded depth"),
        (axes[1], "damaged_depth", "damaged depth"),
    ):
        for colour, v in zip(colours, velocities, strict=True):
            mean, std, xs = [], [], []
            for p in porosities:
                sel = _select(ds, porosity=p, impact_velocity=v)
                if sel.size == 0:
                    continue
                vals = ds[name].isel(case=sel).values * 1e3
                # porosity not swept: the porosity the cases were built with
                xs.append(p if p == p else float(ds["measured_porosity"].isel(case=sel).mean()))
                mean.append(np.mean(vals))
                std.append(np.std(vals))
            ax.errorbar(xs, mean, yerr=std, color=colour, marker="o", capsize=3,
                        label=_label("impact_velocity", v))  # fmt: skip
        ax.axhline(length, color="grey", ls=":", lw=0.8)
        ax.set_title(f"{title} (mean and spread over seeds)")
        ax.set_xlabel("porosity")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("depth (mm)")
    axes[0].legend(fontsize=8)
    return _save(fig, out / "shielding.png", plt)


def plot_damage_fraction(ds, out: Path, plt) -> Path:
    porosities = _values(ds, "porosity")
    velocities = _values(ds, "impact_velocity")
    fig, ax = plt.subplots(figsize=(5, 3.6))
    colours = plt.cm.plasma(np.linspace(0, 0.8, len(porosities)))
    for colour, p in zip(colours, porosities, strict=True):
        mean, std, xs = [], [], []
        for v in velocities:
            sel = _select(ds, porosity=p, impact_velocity=v)
            if sel.size == 0:
                continue
            vals = ds["damage_fraction"].isel(case=sel, time=-1).values
            xs.append(v)
            mean.append(np.nanmean(vals))
            std.append(np.nanstd(vals))
        ax.errorbar(xs, mean, yerr=std, color=colour, marker="o", capsize=3,
                    label=_label("porosity", p))  # fmt: skip
    ax.set_xlabel("impact velocity (m/s)")
    ax.set_ylabel("final damage fraction (broken / initial bonds)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, out / "damage_fraction.png", plt)


def default_case(ds) -> int:
    """The case of the damage map: the most porous at the highest velocity, first seed."""
    ok = np.flatnonzero(ds["status"].values == "ok")
    key = []
    for i in ok:
        p = float(ds["porosity"].values[i]) if "porosity" in ds.coords else 0.0
        v = float(ds["impact_velocity"].values[i]) if "impact_velocity" in ds.coords else 0.0
        key.append((p, v, -i))
    return int(ok[max(range(len(ok)), key=lambda k: key[k])])


def plot_damage_map(case_file: Path, out: Path, plt) -> Path:
    import xarray as xr

    with xr.open_dataset(case_file, engine="netcdf4") as ds:
        x = ds["particle_depth"].values * 1e3
        y = ds["particle_y"].values * 1e3
        dmg = ds["particle_damage"].values
        cid = ds.attrs.get("case_id", case_file.stem)
        title = (
            f"case {cid}: porosity {float(ds['measured_porosity']):.3f}, "
            f"{ds.attrs.get('case.drive.velocity', float('nan')):g} m/s, "
            f"seed {ds.attrs.get('case.seed', '?')}"
        )
        d = ds.attrs.get("case.sample.particle_diameter", 10e-6) * 1e3
    aspect = (np.ptp(y) + d) / max(np.ptp(x) + d, 1e-12)
    fig, ax = plt.subplots(figsize=(9, max(2.2, 9 * aspect + 0.9)))
    # marker area ~ one particle at this scale
    pts = (fig.get_figwidth() * 72 * d / max(np.ptp(x) + d, 1e-12)) ** 2
    sc = ax.scatter(x, y, c=dmg, s=pts, marker="h", cmap="magma_r", vmin=0, vmax=1, lw=0)
    ax.set_aspect("equal")
    ax.set_xlabel("depth below the impact face at rest (mm)")
    ax.set_ylabel("y at rest (mm)")
    ax.set_title(title, fontsize=9)
    fig.colorbar(sc, ax=ax, label="broken / initial bonds", fraction=0.03, pad=0.02)
    return _save(fig, out / f"damage_map_{cid}.png", plt, dpi=150)


def make_report(study_nc: Path, case: str | None = None) -> list[Path]:
    """Write the summary plots next to ``study.nc``; returns their paths."""
    import xarray as xr

    plt = _plt()
    study_nc = Path(study_nc)
    out = study_nc.parent
    with xr.open_dataset(study_nc, engine="netcdf4") as ds:
        ds = ds.load()
    if not np.any(ds["status"].values == "ok"):
        raise ValueError(f"{study_nc}: no finished case to plot")
    paths = [
        plot_free_surface(ds, out, plt),
        plot_damage_profiles(ds, out, plt),
        plot_shielding(ds, out, plt),
        plot_damage_fraction(ds, out, plt),
    ]
    ids = [str(c) for c in ds["case_id"].values]
    if case is None:
        cid = ids[default_case(ds)]
    else:
        matches = [c for c in ids if c.startswith(case)]
        if len(matches) != 1:
            raise ValueError(f"--case {case!r} matches {len(matches)} cases of this study")
        cid = matches[0]
    case_file = out / ds.attrs.get("cases_dir", "cases") / f"{cid}.nc"
    if not case_file.exists():
        raise ValueError(f"case {cid} has no result file ({case_file})")
    paths.append(plot_damage_map(case_file, out, plt))
    return paths
