"""A file of cases, of either kind: a study file's sweep (``spec.load_study``) or an explore
file's points that have run (``explore.as_study``), and its combined dataset. The commands
that read results (plan, status, report, show, prune) and :func:`open_study` take both through
here, so that neither loader imports the other (they did, in a circle), and ``combine`` (which
the runner imports) imports neither (issue 36)."""

from __future__ import annotations

import json
from pathlib import Path

from lsmstudy.study.header import StudyError, read_file
from lsmstudy.study.spec import MAX_CASES, Study, load_study


def read_study(path: str | Path, text: str | None = None, max_cases: int = MAX_CASES) -> Study:
    """The Study of a study file or of an explore file; StudyError naming the file and key."""
    path, text, data = read_file(path, text)
    if "explore" in data and "sweep" not in data:
        from lsmstudy.study.explore import as_study

        return as_study(path, text)
    return load_study(path, text, max_cases)


def study_file_of(path: str | Path, current: bool = True) -> Path:
    """``study.nc`` of a study file (checked to be current), or the path itself if it is a
    netCDF file."""
    path = Path(path)
    if path.suffix == ".nc":
        if not path.is_file():
            raise StudyError(path, "", "no such file")
        return path
    study = read_study(path)
    nc = study.output / "study.nc"
    if current:
        from lsmstudy.study.combine import check_current  # xarray: only where it is read

        check_current(study, nc)
    return nc


def open_study(path: str | Path, grid: bool = True):
    """A study's combined dataset; with ``grid``, an N-D grid over the swept parameters.

    ``path`` is a study file (its ``study.nc`` is opened) or a ``study.nc``. In the grid each
    sweep factor is a dimension named by its (first) parameter; parameters zipped with it are
    coordinates along that dimension.
    """
    from lsmstudy.run.dataset import open_dataset

    ds = open_dataset(study_file_of(path))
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
