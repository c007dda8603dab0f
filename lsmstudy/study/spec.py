"""Study files: a TOML scene plus a sweep, expanded into cases with stable ids.

A study file has the case's sections (``[material]``, ``[sample]``, ``[drive]``, ``[voids]``,
``[grains]``, ``[fracture]``, ``[numerics]``, ``[outputs]``, a top-level ``seed``), a
``[study]`` section (``name``, ``output``) and an optional ``[sweep]``::

    [sweep]
    "voids.porosity" = [0.0, 0.05, 0.10]          # a list
    "drive.velocity" = {start = 300.0, stop = 600.0, num = 4}   # evenly spaced, both ends
    seed = {count = 3}                            # seeds 0, 1, 2 (or a list)
    [[sweep.zip]]                                 # these vary together (one factor)
    "voids.diameter" = [30e-6, 50e-6]
    "grains.size" = [0.0, 40e-6]

The cases are the Cartesian product of the factors (each plain key one factor, each zip group
one factor), in file order, the last factor varying fastest. See docs/study-file.md.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lsmstudy import MODEL_VERSION
from lsmstudy.model.case import (
    SCHEMA,
    TOP_LEVEL,
    CaseError,
    case_identity,
    check_value,
    nearest,
    param,
    resolve_case,
    section_identity,
)
from lsmstudy.model.case import _check_consistency as check_consistency
from lsmstudy.study.header import (  # noqa: F401 (the front door's names, used from here too)
    STUDY_KEYS,
    StudyError,
    read_file,
    read_header,
    read_text,
)

# the paper's four parameters get short names in the combined dataset
SHORT_NAMES = {
    "voids.porosity": "porosity",
    "voids.diameter": "void_diameter",
    "drive.velocity": "impact_velocity",
    "seed": "seed",
}
PAPER_KEYS = tuple(SHORT_NAMES)


def swept_label(swept: dict) -> str:
    """``voids.porosity = 0.1, seed = 2``: a case's swept values, for messages."""
    return ", ".join(f"{k} = {v!r}" for k, v in swept.items())


def in_case(swept: dict) -> str:
    """`` (in the case voids.porosity = 0.1)``, or nothing for a study without a sweep."""
    return f" (in the case {swept_label(swept)})" if swept else ""


def plural(count: int, noun: str) -> str:
    return f"{count} {noun}{'' if count == 1 else 's'}"


def coordinate_name(key: str) -> str:
    """Name of a swept parameter's coordinate in the combined dataset."""
    return SHORT_NAMES.get(key, key)


@dataclass
class Case:
    id: str
    index: int
    case: dict  # resolved
    swept: dict  # dotted key -> value
    #: load_study's: the JSON of the swept values but the seed, equal exactly where
    #: ``cost.point_key`` is (``Study.point_key``); None: not made
    point: str | None = field(default=None, compare=False, repr=False)


@dataclass
class Study:
    path: Path
    text: str
    name: str
    output: Path
    base: dict  # the scene sections as given
    factors: list  # [[key, ...], values: list of tuples]
    cases: list = field(default_factory=list)
    #: load_study's: every case is the base case with its swept values set, so two cases have
    #: the same parameters where their swept values are the same (``point_key``, ``flyer_key``)
    from_sweep: bool = False

    @property
    def swept_keys(self) -> list[str]:
        return [k for keys, _ in self.factors for k in keys]

    @property
    def cases_dir(self) -> Path:
        return self.output / "cases"

    def case_file(self, case_id: str) -> Path:
        return self.cases_dir / f"{case_id}.nc"

    def failed_file(self, case_id: str) -> Path:
        return self.cases_dir / f"{case_id}.failed.json"

    def point_key(self, case: Case) -> str:
        """``cost.point_key`` (equal where two cases' parameters but the seed have the same
        JSON), or a key equal exactly where it is: ``case.point``, where the cases are a
        sweep's (``from_sweep``: the rest is the base's in every case, and a resolved swept
        value is the swept value itself, ``check_value`` of a checked value being that value).
        """
        if case.point is not None:
            return case.point
        from lsmstudy.study import cost

        return cost.point_key(case)

    def flyer_key(self, case: Case) -> str:
        """``cost.flyer_key`` (the drive, material and particle diameter), or a key equal
        exactly where it is: from the swept values among them, where the cases are a sweep's
        (one key for all where none is swept)."""
        if not self.from_sweep:
            from lsmstudy.study import cost

            return cost.flyer_key(case)
        keys = self._flyer_swept
        return json.dumps([case.swept[k] for k in keys]) if keys else ""

    @functools.cached_property
    def _flyer_swept(self) -> list[str]:
        d = "sample.particle_diameter"
        return [k for k in self.swept_keys if k.startswith(("drive.", "material.")) or k == d]


class CaseSet:
    """The resolved cases of a study made one case at a time (converge's levels, calibrate's
    virtual experiments, explore's points), in the order added: each resolved and its id made
    once, a case added again kept once, and a CaseError raised as the caller's error naming
    where the case came from (``error(path, key, message)``, a StudyError)."""

    def __init__(self, path: Path, error: type = StudyError):
        self.path, self.error = Path(path), error
        self.cases: dict[str, Case] = {}

    def add(self, case: dict, swept: dict, where: str) -> str:
        """Resolve ``case`` (an unresolved mapping), keep it under its id; returns the id."""
        try:
            resolved = resolve_case(case)
        except CaseError as exc:
            raise self.error(self.path, exc.key, f"{exc.message} ({where})") from None
        cid = case_id(resolved)
        if cid not in self.cases:
            self.cases[cid] = Case(cid, len(self.cases), resolved, swept)
        return cid

    def study(self, text: str, name: str, output: Path, base=None, factors=()) -> Study:
        """The Study of these cases, on the platform of ``run`` (its folder, resume, lock)."""
        return Study(
            self.path, text, name, output, {} if base is None else base, list(factors),
            list(self.cases.values()),
        )  # fmt: skip


def case_id(resolved: dict) -> str:
    """A hash of the full resolved parameters and the model version (12 hex digits); keys
    added later are left out while at their default (``case.case_identity``)."""
    blob = json.dumps({"model": MODEL_VERSION, "case": case_identity(resolved)}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:12]


def _too_many(path, key: str, count: int, limit: int) -> None:
    if count > limit:
        raise StudyError(
            path,
            f"sweep.{key}",
            f"{count:,} values, more cases than the limit of {limit:,} (--max-cases raises it)",
        )


def _values(path, key: str, spec: Any, limit: int = 100_000) -> list:
    """The values of one swept key: a list, {start, stop, num} or (seed) {count}; a count
    or num above ``limit`` is refused before anything is built."""
    if isinstance(spec, dict):
        if key == "seed" and set(spec) <= {"count", "start"} and "count" in spec:
            count, start = spec["count"], spec.get("start", 0)
            if not isinstance(count, int) or count < 1 or not isinstance(start, int):
                raise StudyError(path, f"sweep.{key}", "count must be a positive integer")
            _too_many(path, key, count, limit)
            return list(range(start, start + count))
        if set(spec) != {"start", "stop", "num"}:
            alt = " (or {count} for seeds)" if key == "seed" else ""
            raise StudyError(
                path, f"sweep.{key}", f"a range is {{start, stop, num}}{alt}, got {sorted(spec)}"
            )
        num = spec["num"]
        if not isinstance(num, int) or num < 1:
            raise StudyError(path, f"sweep.{key}", f"num must be a positive integer, got {num!r}")
        _too_many(path, key, num, limit)
        ends = (spec["start"], spec["stop"])
        if any(isinstance(v, bool) or not isinstance(v, int | float) for v in ends):
            raise StudyError(path, f"sweep.{key}", f"start and stop must be numbers, got {ends}")
        values = np.linspace(float(ends[0]), float(ends[1]), num).tolist()
        return [int(round(v)) for v in values] if param(key).kind == "int" else values
    if not isinstance(spec, list):
        raise StudyError(path, f"sweep.{key}", f"expected a list of values, got {spec!r}")
    if not spec:
        raise StudyError(path, f"sweep.{key}", "an empty list sweeps nothing")
    return list(spec)


def _check_key(path, key: str) -> None:
    try:
        param(key)
    except CaseError as exc:
        raise StudyError(path, f"sweep.{key}", f"names nothing: {exc.message}") from None


def _one_value(path, key: str, value: Any) -> Any:
    """A swept value is a scalar: a list of times (outputs.snapshots) is set in its section."""
    if isinstance(value, list | dict):
        raise StudyError(
            path,
            f"sweep.{key}",
            f"a swept value is one number or name, got {value!r} (a list of times is set in "
            "its section, not swept; sweep a count instead)",
        )
    return _check_value(path, key, value)


def _check_value(path, key: str, value: Any) -> Any:
    try:
        return check_value(key, param(key), value)
    except CaseError as exc:
        raise StudyError(path, f"sweep.{key}", exc.message) from None


def parse_sweep(path, sweep: Any, max_cases: int = 100_000) -> list:
    """The sweep's factors: [(keys, [value tuples])], in file order."""
    if not isinstance(sweep, dict):
        raise StudyError(path, "sweep", "expected a table")
    if not sweep:
        raise StudyError(path, "sweep", "names nothing: give at least one dotted key")
    factors = []
    for key, spec in sweep.items():
        if key == "zip":
            groups = spec if isinstance(spec, list) else [spec]
            for g, group in enumerate(groups):
                if not isinstance(group, dict) or len(group) < 2:
                    raise StudyError(path, f"sweep.zip[{g}]", "a zip group needs two keys or more")
                keys = list(group)
                cols = []
                for k in keys:
                    _check_key(path, k)
                    values = _values(path, k, group[k], max_cases)
                    cols.append([_one_value(path, k, v) for v in values])
                lengths = {len(c) for c in cols}
                if len(lengths) > 1:
                    sizes = ", ".join(f"{k}: {len(c)}" for k, c in zip(keys, cols, strict=True))
                    raise StudyError(
                        path, f"sweep.zip[{g}]", f"the lists differ in length ({sizes})"
                    )
                factors.append((keys, list(zip(*cols, strict=True))))
            continue
        _check_key(path, key)
        values = [_one_value(path, key, v) for v in _values(path, key, spec, max_cases)]
        factors.append(([key], [(v,) for v in values]))
    seen = [k for keys, _ in factors for k in keys]
    dup = {k for k in seen if seen.count(k) > 1}
    if dup:
        raise StudyError(path, "sweep", f"{', '.join(sorted(dup))} swept twice")
    return factors


def _nested(base: dict) -> list[tuple[str, str]]:
    """(section, key) of a resolved case's lists and tables (``outputs.snapshots``)."""
    return [
        (section, k)
        for section, value in base.items()
        if isinstance(value, dict)
        for k, v in value.items()
        if isinstance(v, list | dict)
    ]


def _resolve_swept(
    base: dict,
    swept: dict,
    nested: list | None = None,
    checked: bool = False,
    consistent: bool = False,
) -> dict | None:
    """``resolve_case`` of the base case with the swept values set, from the base's resolved
    case: each key is checked on its own (``check_value``), so only the swept keys are checked
    again, then the case as a whole (``check_consistency``). The same dict as
    ``resolve_case`` (tests/test_study.py); planning 10,000 cases no longer checks every key
    of every case. None where a swept key is not a plain key (the full path then runs).

    Where the caller resolves many cases from one base (``load_study``): ``nested`` is
    ``_nested(base)``; ``checked``, the swept values are ``check_value``'s own (``parse_sweep``
    made them so, and checking a checked value gives it back); ``consistent``, a case of the
    same values but the seed has passed ``check_consistency``, which reads no seed
    (tests/test_study.py)."""
    if nested is None:
        nested = _nested(base)
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    for key, value in swept.items():
        section, dot, name = key.partition(".")
        if checked:  # a plain key (parse_sweep checked it) of a section of the base
            if dot:
                out[section][name] = _copy(value)
            else:
                out[key] = _copy(value)
            continue
        try:
            p = param(key)
        except CaseError:
            return None
        if dot:
            if not isinstance(out.get(section), dict):
                return None
            out[section][name] = check_value(key, p, _copy(value))
        else:
            out[key] = check_value(key, p, _copy(value))
    for section, k in nested:  # no list or table shared between two cases
        value = out[section][k]
        if isinstance(value, list | dict):
            out[section][k] = copy.deepcopy(value)
    if not consistent:
        check_consistency(out)
    return out


def _copy(value: Any) -> Any:
    """``copy.deepcopy``, which returns a number, a string or None as it is, without its cost."""
    return value if type(value) in _ATOMS else copy.deepcopy(value)


_ATOMS = {float, int, str, bool, type(None)}


class _Ids:
    """:func:`case_id` of the cases of a sweep resolved from one base case: the text hashed is
    the same, character for character (``json.dumps`` of a dict with ``sort_keys`` and the
    default separators is its sorted items' ``"key": value`` joined by ", "), so the id is
    (tests/test_study.py), made of parts: the JSON of each section the sweep leaves alone is
    the base's, made once; that of a swept section is made once per combination of the values
    of the factors that set its keys (``combo``: each factor's value index)."""

    def __init__(self, base: dict, factors: list):
        ident = case_identity(base)
        setters = {}  # section: the indices of the factors that set its keys
        for f, (keys, _) in enumerate(factors):
            for k in keys:
                setters.setdefault(k.split(".", 1)[0], set()).add(f)
        # the text: the fixed runs between the swept sections, each joined once
        self.fixed, self.swept, run = [], [], ['{"case": {']
        for n, s in enumerate(sorted(ident)):
            sep = ", " if n else ""
            if s not in setters:
                run.append(f"{sep}{json.dumps(s)}: {json.dumps(ident[s], sort_keys=True)}")
                continue
            run.append(f"{sep}{json.dumps(s)}: ")
            self.fixed.append("".join(run))
            self.swept.append((s, tuple(sorted(setters[s])), {}))
            run = []
        run.append("}, " + json.dumps("model") + ": " + json.dumps(MODEL_VERSION) + "}")
        self.fixed.append("".join(run))
        # the text is ASCII (json.dumps escapes the rest): its first run is hashed once
        self.head = hashlib.sha256(self.fixed[0].encode())
        self.rest = list(zip(self.swept, self.fixed[1:], strict=True))

    def __call__(self, resolved: dict, combo: tuple) -> str:
        """The id of ``_resolve_swept(base, swept)``, ``swept`` the values at ``combo``."""
        parts = []
        for (s, setters, known), after in self.rest:
            at = tuple([combo[f] for f in setters])
            text = known.get(at)
            if text is None:
                text = known[at] = json.dumps(section_identity(s, resolved[s]), sort_keys=True)
            parts += (text, after)
        h = self.head.copy()
        h.update("".join(parts).encode())
        return h.hexdigest()[:12]


def _set(case: dict, key: str, value: Any) -> None:
    if "." in key:
        section, name = key.split(".", 1)
        case.setdefault(section, {})[name] = value
    else:
        case[key] = value


def _hint(key: str) -> str:
    """Why a known top-level key shows up inside a section: TOML reads every key after a
    ``[section]`` header as that section's key."""
    section, _, name = key.partition(".")
    if name in TOP_LEVEL or name in ("study", "sweep"):
        return (
            f"; a top-level key such as {name!r} must come before the first [section] "
            f"(TOML reads it as {section}.{name} here)"
        )
    return ""


def _check_materials(path, cases, swept_keys: list | None = None) -> None:
    """Build each distinct material once, so that a bad preset or a Poisson's ratio the
    lattice cannot represent is a message here, not a traceback in a worker. ``swept_keys``:
    the cases are a sweep's (``Study.from_sweep``), with these keys swept."""
    from lsmstudy.model.materials import MaterialError, resolve_material, springs

    if swept_keys is not None and not any(k.startswith("material.") for k in swept_keys):
        cases = cases[:1]  # every case's material is the base's: the first stands for all
    seen = set()
    for c in cases:
        mat = c.case["material"]
        try:
            key = tuple(sorted(mat.items()))
            hash(key)
        except TypeError:  # a list among the values
            key = json.dumps(mat, sort_keys=True)
        if key in seen:
            continue
        seen.add(key)
        spec = {k: v for k, v in mat.items() if v is not None and k != "plane"}
        try:
            springs(resolve_material(spec), c.case["sample"]["particle_diameter"], mat["plane"])
        except (MaterialError, TypeError, ValueError) as exc:
            text = str(exc)
            field = "material.preset" if "preset" in text else "material"
            if "Poisson" in text:
                field = "material.poisson_ratio"
            swept = {k: v for k, v in c.swept.items() if k.startswith(("material.", "sample."))}
            raise StudyError(path, field, f"{text}{in_case(swept)}") from None


# a study of more cases than this is refused before it is expanded (--max-cases raises it)
MAX_CASES = 100_000


def load_study(path: str | Path, text: str | None = None, max_cases: int = MAX_CASES) -> Study:
    """Read, check and expand a study file; raises StudyError naming the file and key.

    Relative paths in the file (``[study] output``, and the default ``results/<name>``) are
    relative to the study file's folder, not to where the command runs.
    """
    path, text, data = read_file(path, text)
    if "explore" in data and "sweep" not in data:
        raise StudyError(
            path, "explore", "an explore file: read it with reader.read_study (or explore.load)"
        )
    allowed = [*SCHEMA, *TOP_LEVEL, "study", "sweep"]
    for key in data:
        if key not in allowed:
            raise StudyError(path, key, f"unknown section{nearest(key, allowed)}")
    name, output = read_header(path, data)
    sweep = data.pop("sweep", None)
    factors = [] if sweep is None else parse_sweep(path, sweep, max_cases)
    n_cases = math.prod(len(vals) for _, vals in factors)
    if n_cases > max_cases:
        raise StudyError(
            path,
            "sweep",
            f"expands to {n_cases:,} cases, more than the limit of {max_cases:,} "
            "(--max-cases raises it)",
        )
    study = Study(path, text, name, output, data, factors)
    base = None
    try:
        base = resolve_case(data)  # the base case itself, for errors that name its own key
    except CaseError as exc:
        if not any(k == exc.key for k in study.swept_keys):
            raise StudyError(path, exc.key, exc.message + _hint(exc.key)) from None
    study.from_sweep = True
    ids = {}
    # the base's parts made once (planning 10,000 cases: benchmarks/README.md)
    nested = _nested(base) if base is not None else None
    fast_id = _Ids(base, factors) if base is not None else None
    # the factors that set a key but the seed; the JSON of their values at each combination of
    # their indices, which names a swept point (Case.point) and whose first case was checked
    # as a whole (check_consistency): the point's other cases differ from it by their seed
    setters = [f for f, (keys, _) in enumerate(factors) if any(k != "seed" for k in keys)]
    points = {}
    columns = [[dict(zip(keys, v, strict=True)) for v in vals] for keys, vals in factors]
    for index, combo in enumerate(itertools.product(*[range(len(vals)) for _, vals in factors])):
        swept = {}
        for column, i in zip(columns, combo, strict=True):
            swept.update(column[i])
        at = tuple([combo[f] for f in setters])
        try:
            resolved = (
                _resolve_swept(base, swept, nested, checked=True, consistent=at in points)
                if base is not None
                else None
            )
            if resolved is None:
                case = copy.deepcopy(data)
                for k, v in swept.items():
                    _set(case, k, v)
                resolved = resolve_case(case)
                cid = case_id(resolved)
            else:
                cid = fast_id(resolved, combo)
        except CaseError as exc:
            raise StudyError(path, exc.key, f"{exc.message}{in_case(swept)}") from None
        point = points.get(at)
        if point is None:
            point = points[at] = json.dumps(
                {k: v for k, v in swept.items() if k != "seed"}, sort_keys=True
            )
        if cid in ids:
            raise StudyError(path, "sweep", f"cases {ids[cid]} and {index} are the same case")
        ids[cid] = index
        study.cases.append(Case(cid, index, resolved, swept, point))
    _check_materials(path, study.cases, study.swept_keys)
    return study
