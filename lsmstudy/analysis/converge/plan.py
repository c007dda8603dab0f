"""The plan of a convergence study: its levers and outputs, and a convergence file read and
expanded into the cases of a Study (``load_plan``), with each lever's base value, how a level
is set in a case, the finest level and the length of the order fit."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lsmstudy.model.case import AUTO, CaseError, nearest, resolve_case
from lsmstudy.study.header import read_file, read_header
from lsmstudy.study.spec import CaseSet, Study, StudyError

# -- the levers ---------------------------------------------------------------------------
# name: (doc, the base's value from a resolved case, the finest is the "max" or "min" level,
#        the length h of the order fit (a function of the level) or None where no order exists)
LEVERS: dict[str, tuple[str, str, Any]] = {
    "particles_per_void": ("particles per void diameter (d = voids.diameter / n)", "max", "inv"),
    "time_step_factor": ("time-step factor C (dt = C d / c_L)", "min", "id"),
    "end_transits": ("explicit end time, in elastic transits L / c_L", "max", None),
    "settle_tolerance": ("settle_tolerance of the auto end", "min", None),
    "contact_skin": ("contact list skin, in d (no effect on the physics)", "max", None),
    "friction_velocity": ("friction regularisation v_eps / drive velocity", "min", "id"),
    "damping_ratio": ("bond damping ratio zeta", "min", "id"),
    "samples_per_record": ("output samples per free-surface record", "max", "inv"),
    "voids_across": ("sample width, in void diameters", "max", None),
}
CONVENTIONS = {
    "griffith": "G_c held (E_b = G_c d / 2): the strength rises as d^(-1/2)",
    "strength": "strength held (fracture.reference_diameter = the base d; = the strain rule)",
}
STATISTICAL = ("seeds", "voids_across")

# -- the headline outputs ------------------------------------------------------------------
# name: (long name, how its error is scaled)
OUTPUTS: dict[str, tuple[str, str]] = {
    "fs_l2": ("free-surface record, relative L2 over the record", "relative L2"),
    "fs_peak": ("peak free-surface velocity", "/ reference peak"),
    "fs_arrival": ("precursor arrival (10 % of the peak)", "/ transit L / c_L"),
    "fs_precursor": ("precursor amplitude (mean over 0.05-0.25 L / c_L after it)", "/ peak"),
    "damage_fraction": ("final damage fraction", "absolute"),
    "damaged_depth": ("damaged depth", "/ L"),
    "shielded_depth": ("shielded depth", "/ L"),
    "near_collapsed": ("near-half void-collapse fraction", "absolute"),
    "far_collapsed": ("far-half void-collapse fraction", "absolute"),
    "energy_error": ("energy error at the end of the run (its own value)", "value"),
    "energy_error_max": ("largest energy error of the run (its own value)", "value"),
}


class ConvergeError(StudyError):
    """Bad input in a convergence file."""


@dataclass
class Run:
    """One measured point: a group (a lever, a lever under a convention, a combination, the
    seeds) and its level (one value per lever of the group), with its case."""

    group: str
    levers: tuple
    level: tuple
    seed: int
    case_id: str
    reference: bool = False
    base: bool = False


@dataclass
class Plan:
    study: Study
    runs: list
    tolerances: list
    base: dict  # resolved base case
    spec: dict = field(default_factory=dict)


# -- reading a convergence file -------------------------------------------------------------
#: ``time_step_factor = [..., "limit"]``: this share of the base scene's stability limit (its
#: lattice, rotation, damping and flyer; ``scene.time_step_factor_limit``), rounded down to
#: 4 decimals. 0.98 is the share the first accuracy studies typed in (0.85 of the undamped
#: 0.866); a level taken from the limit follows the default when the default moves (the
#: damped default's limit is 0.7956, and a typed 0.85 made every accuracy study unplannable).
LIMIT = "limit"
#: the levers whose level may be 0 (no damping); every other level is > 0 (0 particles per void
#: divided by zero; a time step, an interval, an end or a skin of 0 is no run)
ZERO_LEVELS = ("damping_ratio",)
LIMIT_SHARE = 0.98


def limit_level(base: dict) -> float:
    """The level ``"limit"`` of ``time_step_factor`` for a resolved base case."""
    from lsmstudy.model.scene import time_step_factor_limit

    return math.floor(LIMIT_SHARE * time_step_factor_limit(base) * 1e4) / 1e4


def _numbers(path, key: str, value: Any, integer: bool = False, base: dict | None = None) -> list:
    """A lever's levels checked: numbers >= 0 (``"limit"`` too for ``time_step_factor``, with
    the resolved ``base``: :func:`limit_level`)."""
    if not isinstance(value, list) or not value:
        raise ConvergeError(path, f"converge.{key}", f"expected a non-empty list, got {value!r}")
    out = []
    for v in value:
        if v == LIMIT and key == "time_step_factor" and base is not None:
            out.append(limit_level(base))
            continue
        low = 0 if key in ZERO_LEVELS or key not in LEVERS else None
        if (
            isinstance(v, bool)
            or not isinstance(v, int | float)
            or not math.isfinite(v)
            or (v < 0 if low == 0 else v <= 0)
        ):
            what = ">= 0" if low == 0 else "> 0"
            also = ' (or "limit")' if key == "time_step_factor" else ""
            raise ConvergeError(
                path, f"converge.{key}", f"expected numbers {what}{also}, got {v!r}"
            )
        out.append(int(v) if integer else float(v))
    return out


def base_level(lever: str, base: dict, spr=None) -> float:
    """The base scene's own value of a lever (a resolved case)."""
    s, num = base["sample"], base["numerics"]
    if lever == "particles_per_void":
        return base["voids"]["diameter"] / s["particle_diameter"]
    if lever == "time_step_factor":
        return num["time_step_factor"]
    if lever == "settle_tolerance":
        return num["settle_tolerance"]
    if lever == "contact_skin":
        return num["contact_skin"]
    if lever == "friction_velocity":
        v = num["friction_velocity"]
        return 0.05 if v == AUTO else v / base["drive"]["velocity"]
    if lever == "damping_ratio":
        return num["damping_ratio"]
    if lever == "samples_per_record":
        if base["outputs"]["output_interval"] != AUTO:
            return math.nan
        return auto_samples_per_record(base)
    if lever == "voids_across":
        return s["width"] / base["voids"]["diameter"]
    if lever == "end_transits":
        return math.inf  # auto: the settled end
    raise KeyError(lever)


def auto_samples_per_record(case: dict) -> float:
    """The auto output interval's samples over the record (400, or fewer where one lattice
    transit d / c_L is longer than 1/400 of it: ``clock.auto_output_interval``)."""
    from lsmstudy.model.clock import SAMPLES_PER_RECORD, auto_output_interval
    from lsmstudy.model.scene import geometry

    spr = geometry(case)[1]
    record = record_time(case)[0]
    interval = auto_output_interval(record, spr.d, spr.c_l)
    if interval == record / SAMPLES_PER_RECORD:  # no floor: the level itself, not x / (x / 400)
        return float(SAMPLES_PER_RECORD)
    return record / interval


def record_time(case: dict) -> tuple[float, float]:
    """(the free-surface record's time, the transit L / c_L) of a resolved case, in s."""
    from lsmstudy.model.clock import record_duration
    from lsmstudy.model.flyer import build_flyer
    from lsmstudy.model.scene import geometry

    mat, spr, n_rows, n_cols, n_flyer = geometry(case)
    from lsmstudy.model.lattice import ROW_SPACING

    h = ROW_SPACING * spr.d
    length, flyer = (n_rows - 1) * h, n_flyer * h
    other = build_flyer(case, mat, n_flyer, n_cols)  # a flyer of another material: its c_L
    c_f = None if other is None else other.springs.c_l
    return record_duration(length, flyer, spr.c_l, c_f), length / spr.c_l


def apply_level(case: dict, lever: str, value: float, base: dict) -> None:
    """Set one lever's value in a case (unresolved, edited in place)."""
    sec = lambda name: case.setdefault(name, {})  # noqa: E731
    if lever == "particles_per_void":
        sec("sample")["particle_diameter"] = base["voids"]["diameter"] / value
    elif lever == "time_step_factor":
        sec("numerics")["time_step_factor"] = value
    elif lever == "settle_tolerance":
        sec("numerics")["settle_tolerance"] = value
    elif lever == "contact_skin":
        sec("numerics")["contact_skin"] = value
    elif lever == "friction_velocity":
        sec("numerics")["friction_velocity"] = value * base["drive"]["velocity"]
    elif lever == "damping_ratio":
        sec("numerics")["damping_ratio"] = value
    elif lever == "samples_per_record":
        sec("outputs")["output_interval"] = record_time(base)[0] / value
    elif lever == "voids_across":
        sec("sample")["width"] = value * base["voids"]["diameter"]
    elif lever == "end_transits":
        if math.isfinite(value):
            sec("numerics")["end_time"] = value * record_time(base)[1]
    else:
        raise KeyError(lever)


def finest(lever: str, levels: list) -> float:
    return max(levels) if LEVERS[lever][1] == "max" else min(levels)


def order_length(lever: str, value: float) -> float:
    """The length h of a level in the order fit (error ~ h^p), or NaN."""
    kind = LEVERS[lever][2]
    if kind == "inv":
        return 1.0 / value if value > 0 else math.nan
    if kind == "id":
        return value
    return math.nan


def load_plan(path: str | Path, text: str | None = None) -> Plan:
    """Read a convergence file and expand it into the cases of a Study (ids as ``run``)."""
    path, text, data = read_file(path, text)
    data, spec, name, output, base = _read(path, data)
    conventions, n_seeds, width_seeds = _check_spec(path, spec)
    runs, found = _expand(path, data, base, spec, conventions, n_seeds, width_seeds)
    tolerances = _tolerances(path, spec)
    return Plan(found.study(text, name, output, data), runs, tolerances, base, spec)


def _read(path: Path, data: dict) -> tuple:
    """(the scene's sections, [converge], the study's name, its output folder, the resolved
    base case) of a convergence file's TOML."""
    if "sweep" in data:
        raise ConvergeError(path, "sweep", "a convergence file varies its levers in [converge]")
    spec = data.pop("converge", None)
    if not isinstance(spec, dict) or not spec:
        raise ConvergeError(path, "converge", "a convergence file needs a [converge] section")
    name, output = read_header(path, data)
    try:
        base = resolve_case(data)
    except CaseError as exc:
        raise ConvergeError(path, exc.key, exc.message) from None
    return data, spec, name, output, base


def _check_spec(path: Path, spec: dict) -> tuple[list, int, int]:
    """[converge]'s keys checked: (its conventions, the number of seeds, of width seeds)."""
    known = [*LEVERS, "conventions", "seeds", "width_seeds", "combine", "tolerance"]
    for key in spec:
        if key not in known:
            raise ConvergeError(path, f"converge.{key}", f"unknown key{nearest(key, known)}")
    conventions = spec.get("conventions", ["griffith"])
    for c in conventions:
        if c not in CONVENTIONS:
            raise ConvergeError(
                path, "converge.conventions", f"{c!r} is not one of {', '.join(CONVENTIONS)}"
            )
    n_seeds = spec.get("seeds", 0)
    width_seeds = spec.get("width_seeds", 1)
    for key, v in (("seeds", n_seeds), ("width_seeds", width_seeds)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ConvergeError(path, f"converge.{key}", f"expected a count >= 0, got {v!r}")
    return conventions, n_seeds, width_seeds


def _expand(path, data, base, spec, conventions, n_seeds, width_seeds) -> tuple[list, CaseSet]:
    """(the runs in file order, their cases in the order first met): each lever's
    levels about the base (under each convention for particles_per_void; with each width
    seed for voids_across), each combination's grid, then the seeds."""
    runs, found = [], CaseSet(path, ConvergeError)

    def add(group, levers, level, settings, seed=None, reference=False, is_base=False):
        """One run: ``settings`` [(lever, value)] applied to the base scene (a value equal to
        the base's own is left as the base has it, so the base is one case)."""
        case = copy.deepcopy(data)
        for lever, value in settings:
            if lever == "convention":
                continue
            if value == base_level(lever, base):
                continue
            apply_level(case, lever, value, base)
            if dict(settings).get("convention") == "strength":
                case.setdefault("fracture", {})["reference_diameter"] = base["sample"][
                    "particle_diameter"
                ]
        if seed is not None:
            case["seed"] = seed
        label = f"converge.{group} = {', '.join(map(str, level))}"
        cid = found.add(case, {"group": group, "level": list(map(str, level))}, f"in {label}")
        seed = found.cases[cid].case["seed"]
        runs.append(Run(group, tuple(levers), tuple(level), seed, cid, reference, is_base))

    for lever in LEVERS:
        if lever not in spec:
            continue
        values = _numbers(path, lever, spec[lever], base=base)
        b = base_level(lever, base)
        levels = sorted(set(values) | ({b} if not math.isnan(b) else set()))
        ref = finest(lever, [v for v in levels if math.isfinite(v)] or levels)
        if lever == "voids_across":
            for v in levels:
                for s in range(width_seeds):
                    add(lever, (lever,), (v,), [(lever, v)], s, v == ref, v == b and s == 0)
            continue
        convs = conventions if lever == "particles_per_void" else [None]
        for conv in convs:
            group = lever if conv is None else f"{lever} ({conv})"
            for v in levels:
                settings = [(lever, v)] if conv is None else [("convention", conv), (lever, v)]
                add(group, (lever,), (v,), settings, None, v == ref, v == b)
    for g, combo in enumerate(spec.get("combine", []) or []):
        if not isinstance(combo, dict) or len(combo) != 2 or not set(combo) <= set(LEVERS):
            raise ConvergeError(
                path, f"converge.combine[{g}]", "a combination names two levers with their lists"
            )
        (l1, v1), (l2, v2) = combo.items()
        if "damping_ratio" in combo and LIMIT in combo.get("time_step_factor", []):
            raise ConvergeError(
                path, f"converge.combine[{g}].time_step_factor",
                '"limit" is the base scene\'s limit, which moves with the damping: give the '
                "time steps as numbers in a grid with damping_ratio",
            )  # fmt: skip
        v1, v2 = _numbers(path, l1, v1, base=base), _numbers(path, l2, v2, base=base)
        ref = (finest(l1, v1), finest(l2, v2))
        b = (base_level(l1, base), base_level(l2, base))
        group = f"{l1} x {l2}"
        for x in v1:
            for y in v2:
                add(group, (l1, l2), (x, y), [(l1, x), (l2, y)], None, (x, y) == ref, (x, y) == b)
    for s in range(n_seeds):
        add("seeds", ("seed",), (s,), [], s, False, s == base["seed"])
    return runs, found


def _tolerances(path: Path, spec: dict) -> list[dict]:
    """[converge.tolerance] checked: [{"name", "limits": {output: largest error}}]."""
    tolerances = []
    for t, tol in enumerate(spec.get("tolerance", []) or []):
        if not isinstance(tol, dict) or "name" not in tol:
            raise ConvergeError(path, f"converge.tolerance[{t}]", "needs a name and outputs")
        limits = {k: v for k, v in tol.items() if k != "name"}
        for k, v in limits.items():
            if k not in OUTPUTS:
                raise ConvergeError(
                    path, f"converge.tolerance[{t}].{k}", f"no such output{nearest(k, OUTPUTS)}"
                )
            if isinstance(v, bool) or not isinstance(v, int | float) or v <= 0:
                raise ConvergeError(path, f"converge.tolerance[{t}].{k}", "expected a number > 0")
        tolerances.append({"name": str(tol["name"]), "limits": limits})
    return tolerances
