"""The combined ``study.nc``: every case along a ``case`` dimension, and the N-D view of it.

Per case: every scalar and time series of its own file (time and depth joined outer, NaN where
a case has no sample), a ``status`` ("ok", "failed" or "missing"), the failure ``message``,
the ``case_id`` and one coordinate per swept parameter (the paper's four as ``porosity``,
``void_diameter``, ``impact_velocity`` and ``seed``; any other by its dotted key). Per-particle
and per-void arrays stay in the case files (their sizes differ between cases).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .case import param
from .dataset import write_netcdf
from .runner import case_states, failure, git_commit, now_iso, versions
from .study import Study, coordinate_name, load_study

PER_CASE_ONLY = {"particle", "void"}


def reduced(ds):
    """A case's dataset without its per-particle and per-void arrays."""
    drop = [v for v in ds.variables if set(ds[v].dims) & PER_CASE_ONLY]
    return ds.drop_vars(drop)


def _open_case(path: Path):
    import xarray as xr

    with xr.open_dataset(path, engine="netcdf4") as ds:
        return reduced(ds).load()


def combine(study: Study, cache: dict | None = None):
    """The combined dataset of a study's files (done cases carry data; others NaN).

    ``cache`` maps case ids to datasets already in memory (what a run just wrote), which are
    used instead of reading their files back.
    """
    import xarray as xr

    states = case_states(study)
    cache = cache or {}
    parts = []
    for c in study.cases:
        if states[c.id] == "done":
            ds = reduced(cache[c.id]) if c.id in cache else _open_case(study.case_file(c.id))
            ds.attrs = {}
            parts.append(ds.expand_dims(case=[c.index]))
    if parts:
        combined = xr.concat(
            parts, dim="case", join="outer", data_vars="all", coords="different", compat="equals"
        )
    else:
        combined = xr.Dataset()
    combined = combined.reindex(case=np.arange(len(study.cases)))
    combined["case"].attrs = {"long_name": "case number in the study's expansion order"}
    ids = [c.id for c in study.cases]
    combined = combined.assign_coords(
        case_id=("case", np.array(ids, dtype=object), {"long_name": "stable case id"})
    )
    status, message = [], []
    for c in study.cases:
        st = states[c.id]
        status.append({"done": "ok"}.get(st, st))
        message.append(failure(study, c.id).get("message", "") if st == "failed" else "")
    combined["status"] = ("case", np.array(status, dtype=object), {"long_name": "case status"})
    combined["message"] = (
        "case",
        np.array(message, dtype=object),
        {"long_name": "failure message (empty for a finished case)"},
    )
    for key in study.swept_keys:
        p = param(key)
        values = [c.swept[key] for c in study.cases]
        if p.kind == "bool":
            values = ["true" if v else "false" for v in values]
        arr = np.array(values, dtype=object if p.kind in ("str", "bool") else None)
        combined = combined.assign_coords(
            {coordinate_name(key): ("case", arr, {"units": p.unit or "1", "long_name": p.doc})}
        )
    combined.attrs = {
        "Conventions": "CF-1.8",
        "title": f"lsmstudy study {study.name}",
        "history": f"{now_iso()} lsmstudy run {study.path}",
        "source": "lsmstudy 2D lattice-spring model of plate impact",
        "study_name": study.name,
        "study_file": study.text,
        "swept": json.dumps([[coordinate_name(k) for k in keys] for keys, _ in study.factors]),
        "swept_keys": json.dumps(study.swept_keys),
        "cases_dir": "cases",
        "git_commit": git_commit(),
        **versions(),
    }
    return combined


def write_combined(study: Study, cache: dict | None = None) -> Path:
    return write_netcdf(combine(study, cache), study.output / "study.nc")


def study_file_of(path: str | Path) -> Path:
    """``study.nc`` of a study file, or the path itself if it is a netCDF file."""
    path = Path(path)
    if path.suffix == ".nc":
        return path
    return load_study(path).output / "study.nc"


def open_study(path: str | Path, grid: bool = True):
    """A study's combined dataset; with ``grid``, an N-D grid over the swept parameters.

    ``path`` is a study file (its ``study.nc`` is opened) or a ``study.nc``. In the grid each
    sweep factor is a dimension named by its (first) parameter; parameters zipped with it are
    coordinates along that dimension.
    """
    import xarray as xr

    with xr.open_dataset(study_file_of(path), engine="netcdf4") as ds:
        ds = ds.load()
    if not grid:
        return ds
    factors = json.loads(ds.attrs.get("swept", "[]"))
    if not factors:
        return ds
    leads = [f[0] for f in factors]
    if len(leads) == 1:
        out = ds.swap_dims(case=leads[0])
    else:
        out = ds.set_index(case=leads).unstack("case").transpose(*leads, ...)
    for f in factors:
        for name in f[1:]:
            # a zipped parameter: constant along every other dimension
            other = [d for d in out[name].dims if d != f[0]]
            out = out.assign_coords({name: (f[0], out[name].isel(dict.fromkeys(other, 0)).values)})
    return out
