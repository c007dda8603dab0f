"""``lsmstudy show``: one case's record as text, and with ``--map`` its damage map.

Reads the case file alone (``lsmstudy.run.dataset.open_dataset``); the map is the report's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lsmstudy.analysis.report import FORMATS, ReportError, _plt, plot_damage_map


def describe_case(
    case_file: Path, damage_map: Path | None = None, swept: list[str] | None = None
) -> tuple[str, Path | None]:
    """One case's record as text (and, with ``damage_map``, its damage map drawn there).

    ``swept``: the study's swept keys, each printed with this case's value (so that two cases
    of a study never read alike); a file whose name is not its id is flagged."""
    from lsmstudy.run.dataset import open_dataset

    ds = open_dataset(case_file)
    if "case" not in ds.attrs:
        raise ReportError(f"{case_file}: not a case file of lsmstudy")
    a = ds.attrs
    cid = a.get("case_id", Path(case_file).stem)

    def scalar(name, scale=1.0, fmt=".4g", unit=""):
        if name not in ds:
            return "not recorded"
        v = float(ds[name]) * scale
        return ("NaN" if v != v else format(v, fmt)) + (f" {unit}" if unit else "")

    severe = float(ds["severe_fracture"]) if "severe_fracture" in ds else float("nan")
    shielded = (
        "no severe damage (so no shielded depth)"
        if severe == 0
        else scalar("shielded_depth", 1e3, ".3f", "mm")
    )
    settled = {1.0: "yes", 0.0: "no"}.get(
        float(ds["settled"]) if "settled" in ds else float("nan"), "not recorded"
    )
    fraction = ds["damage_fraction"].values if "damage_fraction" in ds else np.array([np.nan])
    head = [f"case {cid} ({case_file})"]
    stem = Path(case_file).name.split(".", 1)[0]
    if len(stem) == 12 and stem != cid:
        head.append(f"  WARNING: the file is named {stem} but holds case {cid}")
    keys = list(swept or [])
    for key in ("voids.diameter", "grains.size", "drive.material"):
        if key not in keys and f"case.{key}" in a:
            keys.append(key)
    if keys:
        head.append("  " + ", ".join(f"{k} = {a.get(f'case.{k}', '?')}" for k in keys))
    lines = [
        *head,
        f"  study {a.get('study_name', '-')}; status {a.get('status', 'ok')}; "
        f"lsmstudy {a.get('lsmstudy_version', '?')} ({a.get('git_commit', '?')})",
        f"  material {a.get('case.material.preset', a.get('case.material.name', '?'))}, "
        f"sample {float(a.get('case.sample.length', np.nan)) * 1e3:g} x "
        f"{float(a.get('case.sample.width', np.nan)) * 1e3:g} mm at d = "
        f"{float(a.get('case.sample.particle_diameter', np.nan)) * 1e6:g} um; "
        f"{a.get('case.drive.kind', '?')} at {a.get('case.drive.velocity', '?')} m/s; porosity "
        f"{a.get('case.voids.porosity', '?')} (as built {scalar('measured_porosity', fmt='.4f')})"
        f", seed {a.get('case.seed', '?')}",
        f"  {scalar('n_particles', fmt='.0f')} particles, {scalar('n_steps', fmt='.0f')} steps, "
        f"{scalar('wall_time', fmt='.2f', unit='s')}; max energy error "
        f"{scalar('max_energy_error', fmt='.2e')}",
        f"  ended: {a.get('end_reason', 'not recorded')}; settled: {settled}; final damage rate "
        f"{scalar('final_damage_rate', fmt='.3g', unit='s-1')}",
        f"  damaged depth {scalar('damaged_depth', 1e3, '.3f', 'mm')}; shielded depth "
        f"{shielded}; final damage fraction {float(fraction[np.isfinite(fraction)][-1]):.4f}"
        if np.isfinite(fraction).any()
        else "  no damage fraction recorded",
        f"  peak free-surface velocity "
        f"{float(np.nanmax(ds['free_surface_velocity'].values)):.2f} m/s; pullback "
        f"{scalar('pullback_velocity', fmt='.3g', unit='m/s')}; spall strength "
        f"{scalar('spall_strength', 1e-6, '.4g', 'MPa')}",
    ]
    if "probe" in ds.dims and ds.sizes["probe"]:
        lines.append("  probes: depth (mm), peak velocity (m/s), peak compressive stress (MPa)")
        length = float(ds["sample_length"]) if "sample_length" in ds else np.nan
        for q in range(ds.sizes["probe"]):
            depth = float(ds["probe"].values[q])
            v = np.nanmax(ds["probe_velocity"].isel(probe=q).values)
            s = np.nanmax(ds["probe_stress"].isel(probe=q).values) / 1e6
            lines.append(
                f"    {q + 1}: {depth * 1e3:.4f} ({depth / length:.2f} L)  {v:9.2f}  {s:10.1f}"
            )
    fig = None
    if damage_map is not None:
        damage_map = Path(damage_map)
        folder = damage_map.is_dir()  # a folder: the map goes into it, under its own name
        fmt = "png" if folder else damage_map.suffix.lstrip(".").lower() or "png"
        if fmt not in FORMATS:
            raise ReportError(f"--map {damage_map}: not one of {', '.join(FORMATS)}")
        where = damage_map if folder else damage_map.parent
        where.mkdir(parents=True, exist_ok=True)
        import shutil
        import tempfile

        # a file's name: drawn in a scratch folder beside it, then moved there (drawn under its
        # own name in the file's folder, it replaced the report's map of the same case)
        scratch = where if folder else Path(tempfile.mkdtemp(prefix=".map-", dir=where))
        try:
            made = plot_damage_map(Path(case_file), scratch, [fmt], _plt(),
                                   a.get("study_name", ""))  # fmt: skip
            if made.skipped:
                raise ReportError(made.skipped)
            if folder:  # (it wrote a PNG into the folder's parent, then failed: issue 36)
                fig = made.paths[0]
            else:
                made.paths[0].replace(damage_map)
                fig = damage_map
        finally:
            if not folder:
                shutil.rmtree(scratch, ignore_errors=True)
    return "\n".join(lines), fig
