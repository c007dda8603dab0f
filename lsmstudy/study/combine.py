"""The combined ``study.nc``: every case along a ``case`` dimension, and the N-D view of it.

Per case: every scalar and time series of its own file (time joined outer, NaN where a case
has no sample), a ``status`` ("ok", "failed" or "missing"), the failure ``message``, the
``case_id`` and one coordinate per swept parameter (the paper's four, ``porosity``,
``void_diameter``, ``impact_velocity`` and ``seed``, always, swept or not; any other swept one
by its dotted key). Per-particle and per-void arrays stay in the case files (their sizes
differ between cases).

Grids that line up: probes and slabs are numbered, not placed by their depth, so that every
case of a study shares the ``probe`` and ``slab`` coordinates whatever its sample length.
``probe`` is 1..n (plane q sits at q / (n + 1) of the sample length) and ``slab`` is 0..m-1
(from the impact face); their depths in metres, and as fractions of the sample length, are
beside them per case: ``probe_depth(case, probe)``, ``probe_fraction(case, probe)``,
``slab_depth(case, slab)``, ``slab_fraction(case, slab)``. A shorter sample has fewer slabs:
its profile is NaN beyond its rear face.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from lsmstudy.model.case import param
from lsmstudy.run.dataset import open_dataset, write_netcdf
from lsmstudy.study.provenance import (
    case_states,
    failure,
    git_commit,
    now_iso,
    recorded_path,
    study_digest,
    versions,
)
from lsmstudy.study.spec import PAPER_KEYS, Study, StudyError, coordinate_name

PER_CASE_ONLY = {"particle", "void", "broken_bond"}


class StaleResults(StudyError):
    """``study.nc`` (or the folder) does not hold the results of this study file as it is."""


def _numbered(ds):
    """Probes and slabs by number, with their depths (m, and fraction of L) beside.

    Built from the variables in one go (item assignment on a Dataset merges every time).
    """
    import xarray as xr

    length = float(ds.variables["sample_length"].values) if "sample_length" in ds else np.nan
    coords = {n: v for n, v in ds.coords.variables.items() if n not in ("probe", "depth")}
    data = dict(ds.data_vars.variables)
    if "probe" in ds.dims:
        depth = ds.variables["probe"].values
        coords["probe"] = xr.Variable(
            "probe", np.arange(1, depth.size + 1, dtype=np.int32), PROBE_ATTRS
        )
        data["probe_depth"] = xr.Variable("probe", depth, {"units": "m", "long_name": PROBE_LONG})
        data["probe_fraction"] = xr.Variable("probe", depth / length, PROBE_FRACTION)
    if "depth" in ds.dims:
        depth = ds.variables["depth"].values
        for n, v in data.items():
            if "depth" in v.dims:
                dims = tuple("slab" if d == "depth" else d for d in v.dims)
                data[n] = xr.Variable(dims, v.data, v.attrs)
        coords["slab"] = xr.Variable("slab", np.arange(depth.size, dtype=np.int32), SLAB_ATTRS)
        data["slab_depth"] = xr.Variable("slab", depth, {"units": "m", "long_name": SLAB_LONG})
        data["slab_fraction"] = xr.Variable("slab", depth / length, SLAB_FRACTION)
    return xr.Dataset(data, coords=coords)


PROBE_FRACTION = {"units": "1", "long_name": "probe depth / sample length"}
SLAB_FRACTION = {"units": "1", "long_name": "slab centre depth / sample length"}
PROBE_ATTRS = {"units": "1", "long_name": "probe plane number, 1 nearest the impact face"}
PROBE_LONG = "depth of the probe plane below the impact face"
SLAB_ATTRS = {"units": "1", "long_name": "damage-profile slab number, 0 at the impact face"}
SLAB_LONG = "depth of the slab centre below the impact face"


def reduced(ds):
    """A case's dataset without its per-particle and per-void arrays."""
    drop = [n for n, v in ds.variables.items() if set(v.dims) & PER_CASE_ONLY]
    return ds.drop_vars(drop)


def _open_case(path: Path):
    return reduced(open_dataset(path))


def combine(study: Study, cache: dict | None = None):
    """The combined dataset of a study's files (done cases carry data; others NaN).

    ``cache`` maps case ids to datasets already in memory (what a run just wrote), which are
    used instead of reading their files back.
    """
    import xarray as xr

    states = case_states(study)
    cache = cache or {}
    parts, indices = [], []
    reasons = [""] * len(study.cases)
    for c in study.cases:
        if states[c.id] == "done":
            ds = reduced(cache[c.id]) if c.id in cache else _open_case(study.case_file(c.id))
            # read before _numbered, which builds a new dataset without the attributes
            reasons[c.index] = str(ds.attrs.get("end_reason", "not recorded"))
            ds = _numbered(ds)
            ds.attrs = {}
            parts.append(ds)
            indices.append(c.index)
    if parts:
        combined = _stack(parts, indices)
    else:  # every case failed or is missing: study.nc still says so, case by case
        combined = xr.Dataset(coords={"case": np.arange(0, dtype=np.int32)})
    combined = combined.reindex(case=np.arange(len(study.cases), dtype=np.int32))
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
    # the paper's four parameters are coordinates always (swept or not), then any other swept
    keys = [k for k in PAPER_KEYS if k not in study.swept_keys] + study.swept_keys
    combined["end_reason"] = (
        "case",
        np.array(reasons, dtype=object),
        {"long_name": "why the run ended: settled, max_end_time or end_time (empty: no run)"},
    )
    combined["severe_damage_threshold"] = (
        "case",
        np.array([c.case["outputs"]["severe_damage"] for c in study.cases], dtype=float),
        {
            "units": "1",
            "long_name": "outputs.severe_damage: threshold of damaged and shielded depth",
        },
    )
    for key in keys:
        p = param(key)
        if key in study.swept_keys:
            values = [c.swept[key] for c in study.cases]
        else:
            values = [_get(c.case, key) for c in study.cases]
        if p.kind == "bool":
            values = ["true" if v else "false" for v in values]
        text = p.kind in ("str", "bool") or any(isinstance(v, str) for v in values)
        if text:  # "auto" beside numbers (fracture.reference_diameter): every value a name
            values = [v if isinstance(v, str) else f"{v:g}" for v in values]
        arr = np.array(values, dtype=object if text else None)
        combined = combined.assign_coords(
            {coordinate_name(key): ("case", arr, {"units": p.unit or "1", "long_name": p.doc})}
        )
    combined.attrs = {
        "Conventions": "CF-1.8",
        "title": f"lsmstudy study {study.name}",
        "history": f"{now_iso()} lsmstudy run {study.path.name}",
        "study_digest": study_digest(study),
        # relative to study.nc's folder: no machine's folders in the file (older files hold
        # the absolute path, which check_current reads too)
        "study_path": os.path.relpath(study.path.resolve(), study.output.resolve()),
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


def _stack(parts: list, indices: list):
    """The cases' datasets along a new ``case`` dimension.

    When every case has the same variables, probe and slab coordinates, and times that are
    one clock cut at different ends (each case's times the start of the longest's), the arrays
    are stacked directly, shorter runs padded with NaN: xarray's concat compares every
    coordinate of every part, which takes seconds for hundreds of cases. Otherwise the
    coordinates are joined outer (NaN where a case has no sample).
    """
    import xarray as xr

    first = parts[0]
    names = list(first.variables)
    fv = first.variables
    longest = None
    if "time" in first.dims:
        times = [p.variables["time"].values for p in parts if "time" in p.dims]
        longest = max(times, key=len)
        if not all(np.array_equal(t, longest[: t.size]) for t in times):
            longest = False

    def fits(p, n):
        v, w = p.variables[n], fv[n]
        if v.dims != w.dims:
            return False
        if "time" in v.dims:
            return longest is not False and all(
                a == b for d, a, b in zip(v.dims, v.shape, w.shape, strict=True) if d != "time"
            )
        return v.shape == w.shape and (n not in first.dims or np.array_equal(v.values, w.values))

    same = all(list(p.variables) == names and all(fits(p, n) for n in names) for p in parts[1:])
    if not same:
        parts = _with_every_variable(parts)
        cased = [p.expand_dims(case=[i]) for p, i in zip(parts, indices, strict=True)]
        return xr.concat(
            cased, dim="case", join="outer", data_vars="all", coords="different", compat="equals"
        )

    def padded(v):
        values = v.values
        if "time" not in v.dims or values.shape[v.dims.index("time")] == longest.size:
            return values
        axis = v.dims.index("time")
        width = [(0, 0)] * values.ndim
        width[axis] = (0, longest.size - values.shape[axis])
        return np.pad(values.astype(float), width, constant_values=np.nan)

    data, coords = {}, {"case": ("case", np.asarray(indices, dtype=np.int32))}
    for n in names:
        v = fv[n]
        if n == "time":
            coords[n] = (v.dims, longest, v.attrs)
            continue
        if n in first.dims:
            coords[n] = (v.dims, v.values, v.attrs)
            continue
        stacked = np.stack([padded(p.variables[n]) for p in parts])
        target = coords if n in first.coords else data
        target[n] = (("case", *v.dims), stacked, v.attrs)
    return xr.Dataset(data, coords=coords)


def _with_every_variable(parts: list) -> list:
    """Each case with every data variable of any case (NaN where its file has none), so that
    files written before a variable existed still combine with newer ones."""
    import xarray as xr

    example = {}
    for p in parts:
        for n, v in p.data_vars.variables.items():
            example.setdefault(n, v)
    out = []
    for p in parts:
        missing = {}
        for n, v in example.items():
            if n in p.variables or not set(v.dims) <= set(p.dims):
                continue
            shape = tuple(p.sizes[d] for d in v.dims)
            missing[n] = xr.Variable(v.dims, np.full(shape, np.nan), v.attrs)
        out.append(p.assign(missing) if missing else p)
    return out


def _get(case: dict, key: str):
    section, _, name = key.rpartition(".")
    return case[section][name] if section else case[name]


def write_combined(study: Study, cache: dict | None = None) -> Path:
    return write_netcdf(combine(study, cache), study.output / "study.nc")


def check_current(study: Study, nc: Path) -> None:
    """Raise StaleResults unless ``nc`` is this study file's ``study.nc``, as the file is now."""
    if not nc.exists():
        raise StaleResults(nc, "", "no such file; run the study first ('lsmstudy run')")
    import netCDF4

    with netCDF4.Dataset(nc) as f:
        digest = getattr(f, "study_digest", None)
        origin = getattr(f, "study_path", None)
    if digest == study_digest(study):
        return
    raw = origin
    origin = recorded_path(origin, nc.parent) if origin else "an older lsmstudy"
    if origin != str(study.path.resolve()):
        named = origin
        if raw and not Path(origin).exists():  # a study.nc copied in from elsewhere
            named = f"recorded as {raw}, which is not here: a study.nc copied from elsewhere?"
        raise StaleResults(
            study.path,
            "",
            f"{nc} holds the results of another study file ({named}) that writes to the same "
            "folder; give one of them its own [study] name or output",
        )
    raise StaleResults(
        study.path,
        "",
        f"the study file changed since {nc} was written (other cases); run it again "
        "('lsmstudy run') to compute the new cases and rewrite study.nc",
    )
