"""What produced a study's files, and what state they are in: read from the files alone.

The runner (which writes the files) and ``combine`` (which stacks them into ``study.nc``) both
use this module, and neither imports the other for it. Nothing here imports numba, xarray or
dask at module level, so the CLI's ``status`` stays fast.

- provenance: :func:`git_commit`, :func:`versions`, :func:`now_iso`, and
  :func:`study_digest`, the content fingerprint that ties ``study.nc`` and ``study.toml`` to
  the study file that produced them;
- file state: :func:`case_states`, the failure records, :func:`orphans` (files in ``cases/``
  that belong to no case of the study) and :func:`results_owner` (whose results a folder
  holds);
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import stat
import subprocess
import sys
import traceback
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from lsmstudy import __version__
from lsmstudy.run.files import atomic_text
from lsmstudy.study.header import STUDY_RECORD

if TYPE_CHECKING:
    from lsmstudy.study.spec import Study


# -- provenance -----------------------------------------------------------------------------
@functools.cache
def git_commit() -> str:
    """The git commit of the lsmstudy source in use ("unknown" outside a checkout)."""
    here = Path(__file__).resolve().parents[1]  # the lsmstudy package
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        )
        if out.returncode != 0:
            return "unknown"
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--", "."],
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() + ("-dirty" if dirty else "")


def versions() -> dict[str, str]:
    import dask
    import numba
    import numpy
    import xarray

    return {
        "lsmstudy_version": __version__,
        "numpy_version": numpy.__version__,
        "numba_version": numba.__version__,
        "xarray_version": xarray.__version__,
        "dask_version": dask.__version__,
        "python_version": sys.version.split()[0],
    }


def now_iso() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def study_digest(study: Study) -> str:
    """A fingerprint of what a study computes: its name and its cases (ids, in order).

    Case ids hash the full resolved physics, so an edited value changes the digest, while a
    comment, the key order or a default spelled out does not.
    """
    blob = json.dumps({"name": study.name, "cases": [c.id for c in study.cases]})
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


# -- file state -----------------------------------------------------------------------------
# (path, size, mtime, inode) -> problem, so one process opens each case file once
_CHECKED: dict = {}


def case_file_problem(path: Path, cid: str) -> str:
    """Why ``path`` is not the finished case ``cid`` ("" when it is): it must be a regular
    file that opens as netCDF (a truncated file does not: HDF5 checks its end), whose
    ``case_id`` attribute (where it has one) is its name's id, and whose resolved parameters
    (the ``case`` attribute) hash to that id, i.e. are the study's case."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return "missing"
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"
    if not stat.S_ISREG(st.st_mode):
        return "is not a file"
    key = (str(path), st.st_size, st.st_mtime_ns, st.st_ino)
    if key not in _CHECKED:
        _CHECKED[key] = _problem(path, cid)
    return _CHECKED[key]


def _problem(path: Path, cid: str) -> str:
    import netCDF4

    from lsmstudy.study.spec import case_id

    try:
        with netCDF4.Dataset(path) as nc:
            inside = getattr(nc, "case_id", None)
            case = getattr(nc, "case", None)
    except (OSError, RuntimeError, ValueError) as exc:
        return f"cannot be read as netCDF ({exc}: truncated or damaged)"
    if inside is not None and inside != cid:  # (a file of 'lsmstudy case' has no case_id)
        return f"holds case {inside}, not {cid}"
    try:
        same = case_id(json.loads(case)) == cid
    except (TypeError, ValueError, KeyError):
        same = False
    if not same:
        return f"its parameters are not those of case {cid}"
    return ""


def case_states(study: Study) -> dict[str, str]:
    """{case id: "done" | "corrupt" | "failed" | "missing"}, from the files alone.

    "done": ``<id>.nc`` is the case (:func:`case_file_problem`); "corrupt": an entry of that
    name that is not (another case's file, a truncated one, a folder), never served as done.
    """
    return {cid: state for cid, (state, _) in case_report(study).items()}


def case_report(study: Study) -> dict[str, tuple[str, str]]:
    """{case id: (state, why)}: :func:`case_states` with the reason of a corrupt entry."""
    try:
        names = set(os.listdir(study.cases_dir))
    except OSError:
        names = set()
    out = {}
    for c in study.cases:
        if f"{c.id}.nc" in names:
            why = case_file_problem(study.case_file(c.id), c.id)
            if not why:
                out[c.id] = ("done", "")
                continue
            if why != "missing":
                out[c.id] = ("corrupt", why)
                continue
        if f"{c.id}.failed.json" in names:
            out[c.id] = ("failed", "")
        else:
            out[c.id] = ("missing", "")
    return out


CORRUPT = ".corrupt"


def set_aside(path: Path) -> Path:
    """Move an untrusted entry out of a case's name: ``<id>.nc`` -> ``<id>.nc.corrupt`` (or
    ``.corrupt2``...), kept for the user to inspect; ``lsmstudy prune`` lists such files."""
    n = 1
    while True:
        target = path.with_name(f"{path.name}{CORRUPT}{'' if n == 1 else n}")
        if not os.path.lexists(target):
            os.rename(path, target)
            return target
        n += 1


def _case_ids(study: Study) -> set[str]:
    """The ids of the case files (done or failed) in the study's ``cases/``."""
    try:
        names = os.listdir(study.cases_dir)
    except OSError:
        return set()
    return {n.split(".", 1)[0] for n in names if n.endswith((".nc", ".failed.json"))}


def kept_ids(study: Study) -> dict[str, str]:
    """{case id: study file} of the cases that other study files ran into this folder before
    this one took it over (``run --replace``): never this study's orphans."""
    rec = results_owner(study) or {}
    out = {}
    for prior in rec.get("kept", []) if isinstance(rec.get("kept"), list) else []:
        if isinstance(prior, dict):
            owner = recorded_path(prior.get("study_file"), study.output) or "?"
            out.update({str(cid): owner for cid in prior.get("cases", [])})
    return out


def orphans(study: Study) -> list[Path]:
    """Files in ``cases/`` that belong to no case of this study (an older version of the
    study file), and damage maps of such cases; and the untrusted entries a run set aside
    (``<id>.nc.corrupt``: files, folders or links). The case files of another study file that
    this one took over (``kept_ids``) are not orphans: prune never deletes another study's
    results."""
    ids = {c.id for c in study.cases} | set(kept_ids(study))
    out = []
    if study.cases_dir.is_dir():
        for p in sorted(study.cases_dir.iterdir()):
            if p.name.startswith("."):
                continue
            cid = p.name.split(".", 1)[0]
            if p.name.endswith((".nc", ".failed.json")) and cid not in ids:
                out.append(p)
            elif CORRUPT in p.name:
                out.append(p)
    for p in sorted(study.output.glob("damage_map_*.*")):
        if p.stem.removeprefix("damage_map_") not in ids:
            out.append(p)
    return out


def _relative(path: Path, base: Path) -> str:
    """``path`` relative to the folder ``base`` (both resolved): a record that stays true when
    the study file and its results move together, and that names no machine's folders."""
    return os.path.relpath(Path(path).resolve(), Path(base).resolve())


def recorded_path(recorded: str | None, base: Path) -> str | None:
    """The absolute path a record names: relative to ``base`` (absolute in older records)."""
    if not recorded:
        return None
    return os.path.normpath(os.path.join(Path(base).resolve(), recorded))


def record_owner(study: Study) -> None:
    """Write ``<output>/.study.json``: which study file (its path relative to the folder, and
    its digest) owns the folder, and ``kept``: the study files this one took over from, each
    with the ids of its case files left in ``cases/`` (not this study's to prune)."""
    old = results_owner(study)
    kept = list(old.get("kept", [])) if old and isinstance(old.get("kept"), list) else []
    # what is still another study file's: not this one's own (taken over back), and only the
    # case files still there
    here, mine = _case_ids(study), _relative(study.path, study.output)
    kept = [
        {**k, "cases": [c for c in k.get("cases", []) if c in here]}
        for k in kept
        if isinstance(k, dict) and k.get("study_file") != mine
    ]
    kept = [k for k in kept if k["cases"]]
    if ownership(study)[0] == "foreign":  # taken over (run --replace)
        ours = {c.id for c in study.cases}
        theirs = sorted(here - ours - {c for k in kept for c in k["cases"]})
        if theirs:
            owner = old.get("study_file") if old else f"an unreadable {STUDY_RECORD}"
            kept.append({"study_file": owner, "cases": theirs})
    rec = {"study_file": _relative(study.path, study.output), "digest": study_digest(study)}
    if kept:
        rec["kept"] = kept
    atomic_text(study.output / STUDY_RECORD, json.dumps(rec, indent=1))


def results_owner(study: Study) -> dict | None:
    """The record of the study that last ran into this study's output folder (None: none)."""
    try:
        rec = json.loads((study.output / STUDY_RECORD).read_text())
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) else None


def ownership(study: Study) -> tuple[str, dict | None]:
    """How the folder's results relate to this study file.

    ("none", None): nothing has run here; ("same", rec): this file, unchanged; ("changed",
    rec): this file, edited since (other cases); ("foreign", rec): another study file.
    """
    rec = results_owner(study)
    if rec is None:
        if (study.output / STUDY_RECORD).exists():  # there, but not readable: not ours to take
            return "foreign", {"study_file": f"an unreadable {STUDY_RECORD}"}
        return "none", None
    owner = recorded_path(rec.get("study_file"), study.output)
    same_file = owner == str(study.path.resolve())
    if rec.get("digest") == study_digest(study):
        return "same", rec
    return ("changed" if same_file else "foreign"), {**rec, "study_file": owner}


def failure(study: Study, cid: str) -> dict:
    try:
        return json.loads(study.failed_file(cid).read_text())
    except (OSError, ValueError):
        return {"status": "failed", "message": "(the failure record cannot be read)"}


def failure_line(study: Study, cid: str) -> tuple[str, str]:
    """(status, first line of the message) of a failed case's record."""
    rec = failure(study, cid)
    lines = (rec.get("message") or "").splitlines()
    return str(rec.get("status")), lines[0] if lines else ""


def failure_record(cid: str, exc: BaseException, status: str | None = None) -> dict:
    """What a failed case's .failed.json holds (called inside the ``except``)."""
    return {
        "case_id": cid,
        "status": status or getattr(exc, "status", "error"),
        "error": type(exc).__name__,
        "message": str(exc),
        "traceback": traceback.format_exc(),
    }
