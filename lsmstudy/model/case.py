"""The case: one scene's parameters, with every key declared once (name, default, unit, doc).

A case is a nested mapping with the sections of a study file: ``material``, ``sample``,
``drive``, ``voids``, ``grains``, ``fracture``, ``numerics``, ``outputs`` and a top-level
``seed``. :func:`resolve_case` checks it against :data:`SCHEMA` (unknown keys, types, physical
ranges) and fills in every default, so that what a run used can be written out whole.
"""

from __future__ import annotations

import copy
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from lsmstudy.model.materials import PRESETS

AUTO = "auto"


class CaseError(ValueError):
    """Bad input: names the key (dotted) and what is wrong."""

    def __init__(self, key: str, message: str):
        self.key = key
        self.message = message
        super().__init__(f"{key}: {message}" if key else message)


@dataclass(frozen=True)
class Param:
    """One key: default, accepted kind, SI unit, one-line doc; optional choices and range.

    kind is one of "float", "int", "str", "bool"; ``auto`` allows the string "auto";
    ``low``/``high`` bound a number (``low_open``/``high_open`` make the bound strict).
    ``length`` marks a length in m (checked against the sample size for unit slips).
    """

    default: Any
    kind: str
    unit: str
    doc: str
    choices: tuple | None = None
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    auto: bool = False
    optional: bool = False
    length: bool = False
    times: bool = False  # an int count, or also a list of times (s) > 0
    #: a key added after results existed, whose default reproduces them exactly: a case's id
    #: leaves it out while it is at its default (``case_identity``), so cached results are
    #: still found after an upgrade
    neutral: bool = False


P = Param
SCHEMA: dict[str, dict[str, Param]] = {
    "material": {
        "preset": P(
            "alumina",
            "str",
            "",
            "material preset (alumina, silicon_carbide, "
            "boron_carbide); explicit keys below override it",
            optional=True,
        ),
        "name": P(None, "str", "", "name of a custom material", optional=True),
        "density": P(
            None,
            "float",
            "kg m-3",
            "density (from the preset when omitted)",
            low=0,
            low_open=True,
            optional=True,
        ),
        "youngs_modulus": P(
            None, "float", "Pa", "Young's modulus", low=0, low_open=True, optional=True
        ),
        "poisson_ratio": P(
            None,
            "float",
            "1",
            "Poisson's ratio (plane strain needs <= 1/4)",
            low=-1,
            high=0.5,
            low_open=True,
            high_open=True,
            optional=True,
        ),
        "fracture_energy": P(
            None, "float", "J m-2", "fracture energy G_c", low=0, low_open=True, optional=True
        ),
        "tensile_fracture_energy": P(
            None,
            "float",
            "J m-2",
            "failure energy in tension G_t (criterion griffith: E_n* = G_t d / 2; default G_c)",
            low=0,
            low_open=True,
            optional=True,
            neutral=True,
        ),
        "shear_fracture_energy": P(
            None,
            "float",
            "J m-2",
            "failure energy in shear G_s (criterion griffith: E_s* = G_s d / 2; default G_c)",
            low=0,
            low_open=True,
            optional=True,
            neutral=True,
        ),
        "friction_coefficient": P(
            None, "float", "1", "Coulomb friction between particles", low=0, optional=True
        ),
        "plane": P("strain", "str", "", "2D idealisation", choices=("strain", "stress")),
    },
    "sample": {
        "length": P(
            2e-3,
            "float",
            "m",
            "target length along the impact direction x",
            low=0,
            low_open=True,
            length=True,
        ),
        "width": P(
            0.2e-3,
            "float",
            "m",
            "target width along y (periodic)",
            low=0,
            low_open=True,
            length=True,
        ),
        "particle_diameter": P(
            10e-6,
            "float",
            "m",
            "particle diameter d (= lattice spacing)",
            low=0,
            low_open=True,
            length=True,
        ),
        "rear": P(
            "free",
            "str",
            "",
            "rear face: free (reflects the shock as a release: spall can occur), absorbing "
            "(a dashpot rho c_L on the rear row) or trap (a momentum-trap plate of the target's "
            "material behind the rear face, in contact only, elastic, free to separate: the "
            "soft-recovery set-up)",
            choices=("free", "absorbing", "trap"),
        ),
        "trap_thickness": P(
            "auto",
            "float",
            "m",
            "thickness of the trap plate (rear = trap only); auto: twice the flyer's thickness "
            "(the pulse, 2 L_f long, has wholly crossed the face before the trap's rear "
            "reflects it back), the sample length behind a piston",
            low=0,
            low_open=True,
            auto=True,
            length=True,
            neutral=True,
        ),
    },
    "drive": {
        "kind": P(
            "flyer",
            "str",
            "",
            "flyer plate or constant-velocity piston",
            choices=("flyer", "piston"),
        ),
        "velocity": P(
            100.0, "float", "m s-1", "impact (flyer) or piston velocity", low=0, low_open=True
        ),
        "thickness": P(
            0.5e-3, "float", "m", "flyer thickness (flyer only)", low=0, low_open=True, length=True
        ),
        "material": P(
            "target",
            "str",
            "",
            "flyer material: target (the target's own; its bonds break like the target's) or a "
            "preset (aluminium, copper, steel, tungsten, or a ceramic's); the keys below "
            "override it. A flyer of another material is elastic",
            choices=("target", *PRESETS),
            neutral=True,
        ),
        "density": P(
            None,
            "float",
            "kg m-3",
            "flyer density (from drive.material when omitted)",
            low=0,
            low_open=True,
            optional=True,
            neutral=True,
        ),
        "youngs_modulus": P(
            None,
            "float",
            "Pa",
            "flyer Young's modulus",
            low=0,
            low_open=True,
            optional=True,
            neutral=True,
        ),
        "poisson_ratio": P(
            None,
            "float",
            "1",
            "flyer Poisson's ratio (beyond the lattice's limit, the shear stiffness is given "
            "up and c_L kept exact)",
            low=-1,
            high=0.5,
            low_open=True,
            high_open=True,
            optional=True,
            neutral=True,
        ),
    },
    "voids": {
        "porosity": P(
            0.0, "float", "1", "removed / lattice particles", low=0, high=0.5, high_open=True
        ),
        "diameter": P(
            50e-6,
            "float",
            "m",
            "void diameter D_v (mean, with a spread)",
            low=0,
            low_open=True,
            length=True,
        ),
        "spread": P(
            0.0, "float", "1", "lognormal sigma of the void diameter (0: all equal)", low=0
        ),
    },
    "grains": {
        "size": P(0.0, "float", "m", "mean Voronoi grain size (0: no grains)", low=0, length=True),
        "boundary_strength": P(
            1.0, "float", "1", "bond energy factor across a boundary", low=0, low_open=True
        ),
    },
    "fracture": {
        "criterion": P(
            "griffith",
            "str",
            "",
            "bond breaking: griffith (E_b = G_c d / 2; see reference_diameter), strain "
            "(critical_strain) or none (elastic)",
            choices=("griffith", "strain", "none"),
        ),
        "critical_strain": P(
            0.01, "float", "1", "critical tensile strain (criterion strain)", low=0, low_open=True
        ),
        "reference_diameter": P(
            AUTO,
            "float",
            "m",
            "refinement at a fixed material (criterion griffith): E_b = G_c d_ref / 2 at "
            "d = d_ref, scaled as E_b = G_c d^2 / (2 d_ref), so the failure strain of the lattice "
            "at d_ref is held as d changes (the energy per crack length G_c d / d_ref varies); "
            "auto: a calibrated preset's own reference diameter, else d_ref = d (G_c held, "
            "failure strain ~ d^-1/2)",
            low=0,
            low_open=True,
            auto=True,
            length=True,
        ),
        "weibull_modulus": P(
            0.0, "float", "1", "Weibull modulus of bond-energy disorder (0: none)", low=0
        ),
    },
    "numerics": {
        "time_step_factor": P(0.1, "float", "1", "C in dt = C d / c_L", low=0, low_open=True),
        "end_time": P(
            AUTO,
            "float",
            "s",
            "simulated time after impact; auto: until the end state has settled (at least the "
            "free-surface record's arrival, plateau and release; at most max_end_time)",
            low=0,
            low_open=True,
            auto=True,
        ),
        "max_end_time": P(
            AUTO,
            "float",
            "s",
            "cap of an auto end time; auto: the free-surface record's time plus 20 L / c_L",
            low=0,
            low_open=True,
            auto=True,
        ),
        "settle_tolerance": P(
            1e-3,
            "float",
            "1",
            "settled: damage_fraction changes by at most this over the settling window "
            "(2 L / c_L), and no slab's severity nor void's state changes",
            low=0,
            low_open=True,
        ),
        "damping_ratio": P(
            0.05,
            "float",
            "1",
            "bond dashpot damping ratio zeta (0.05: the lattice does not ring; docs/model.md)",
            low=0,
            high=1,
        ),
        "rotation": P(
            AUTO,
            "bool",
            "",
            "particle rotation; auto: off only where symmetry keeps every rotation zero",
            auto=True,
        ),
        "contacts": P(
            AUTO,
            "bool",
            "",
            "contact search; auto: on where unbonded particles can meet",
            auto=True,
        ),
        "contact_skin": P(
            0.3,
            "float",
            "1",
            "contact list skin, in particle diameters",
            low=0,
            low_open=True,
            high=1,
        ),
        "friction_velocity": P(
            AUTO,
            "float",
            "m s-1",
            "regularisation v_eps of friction; auto: 5 % of the drive velocity",
            low=0,
            low_open=True,
            auto=True,
        ),
        "strip": P(
            AUTO,
            "str",
            "",
            "run a scene with nothing random across its width (no voids, grains or Weibull "
            "disorder) on the narrowest periodic strip of columns that divides the width, and "
            "report its outputs for the whole width (maps tiled, counts scaled; used.numerics."
            "strip_width); the same answer to round-off. off: always the whole width",
            choices=("off",),
            auto=True,
            neutral=True,
        ),
        "energy_tolerance": P(
            0.01,
            "float",
            "1",
            "validity guard: largest energy error accepted (checked at every output sample and "
            "every 256 steps)",
            low=0,
            low_open=True,
        ),
    },
    "outputs": {
        "output_interval": P(
            AUTO,
            "float",
            "s",
            "time between samples; auto: 1/400 of the free-surface record's time, at least "
            "d / c_L, and with an auto end only the end-state checks after the record",
            low=0,
            low_open=True,
            auto=True,
        ),
        "n_probes": P(9, "int", "1", "number of probe planes (0: none)", low=0),
        "bin_rows": P(6, "int", "1", "lattice rows per damage-profile slab", low=1),
        "severe_damage": P(
            0.5,
            "float",
            "1",
            "damage above which a slab is severely damaged",
            low=0,
            high=1,
            low_open=True,
            high_open=True,
        ),
        "snapshots": P(
            0,
            "int",
            "s",
            "field snapshots (per-particle position, damage, velocity, stress sigma_xx): a list of "
            "times after impact, or a count n (times k T / n, T the end time; auto: the "
            "free-surface record's); 0: none",
            low=0,
            times=True,
        ),
        "collapse_ratio": P(
            0.5,
            "float",
            "1",
            "void area ratio below which it is collapsed",
            low=0,
            high=1,
            low_open=True,
            high_open=True,
        ),
    },
}
TOP_LEVEL: dict[str, Param] = {
    "seed": P(0, "int", "1", "random seed of the microstructure", low=0),
}


def nearest(word: str, options) -> str:
    match = difflib.get_close_matches(word, list(options), n=1, cutoff=0.5)
    return f" (did you mean {match[0]!r}?)" if match else ""


def all_keys() -> list[str]:
    keys = [f"{s}.{k}" for s, sec in SCHEMA.items() for k in sec]
    return keys + list(TOP_LEVEL)


def param(dotted: str) -> Param:
    """The Param of a dotted key such as ``voids.porosity`` (or ``seed``)."""
    if dotted in TOP_LEVEL:
        return TOP_LEVEL[dotted]
    section, _, key = dotted.partition(".")
    if section in SCHEMA and key in SCHEMA[section]:
        return SCHEMA[section][key]
    raise CaseError(dotted, f"no such parameter{nearest(dotted, all_keys())}")


INT_MAX = 2**31 - 1
# a number's magnitude (0 apart): beyond it, products of SI values overflow or underflow
FLOAT_RANGE = (1e-100, 1e100)


def check_value(dotted: str, p: Param, value: Any) -> Any:
    """Check one value against its declaration; returns it normalised (ints to float...)."""
    if value is None and p.optional:
        return None
    if p.auto and value == AUTO:
        return AUTO
    if p.times and isinstance(value, list | tuple):
        return _check_times(dotted, value)
    want = {
        "float": "a number",
        "int": "a whole number",
        "str": "a string",
        "bool": "true or false",
    }[p.kind]
    if p.auto:
        want += ' or "auto"'
    if p.kind == "float":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise CaseError(dotted, f"expected {want}, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise CaseError(dotted, f"expected a finite number, got {value!r}")
        if value != 0 and not FLOAT_RANGE[0] <= abs(value) <= FLOAT_RANGE[1]:
            raise CaseError(
                dotted, f"{value:g} is outside the range lsmstudy computes with (1e-100 to 1e100)"
            )
    elif p.kind == "int":
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise CaseError(dotted, f"expected {want}, got {value!r}")
        if abs(value) > INT_MAX:  # every integer is written as a netCDF int (int32)
            raise CaseError(dotted, f"must be at most {INT_MAX} (a netCDF int), got {value:g}")
    elif p.kind == "str":
        if not isinstance(value, str):
            raise CaseError(dotted, f"expected {want}, got {value!r}")
        if p.choices and value not in p.choices:
            raise CaseError(
                dotted, f"{value!r} is not one of {', '.join(p.choices)}{nearest(value, p.choices)}"
            )
    elif p.kind == "bool" and not isinstance(value, bool):
        raise CaseError(dotted, f"expected {want}, got {value!r}")
    if p.kind in ("float", "int"):
        unit = f" {p.unit}" if p.unit and p.unit != "1" else ""
        if p.low is not None and (value < p.low or (p.low_open and value == p.low)):
            op = ">" if p.low_open else ">="
            raise CaseError(dotted, f"must be {op} {p.low:g}{unit}, got {value:g}")
        if p.high is not None and (value > p.high or (p.high_open and value == p.high)):
            op = "<" if p.high_open else "<="
            raise CaseError(dotted, f"must be {op} {p.high:g}{unit}, got {value:g}")
    return value


def _check_times(dotted: str, value) -> list[float]:
    """A list of times (s): finite numbers > 0, returned sorted, without repeats."""
    times = []
    for t in value:
        if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t):
            raise CaseError(dotted, f"expected a count or a list of times in s, got {t!r}")
        if t <= 0:
            raise CaseError(dotted, f"times must be > 0 s (after impact), got {t:g}")
        times.append(float(t))
    return sorted(set(times))


def _unit_hint(value: float, limit: float) -> str:
    for exp, name in ((-6, "um"), (-3, "mm")):
        if value * 10.0**exp <= limit:
            return f" (did you mean {value:g}e{exp}, i.e. {value:g} {name}?)"
    return ""


def resolve_case(case: Mapping[str, Any]) -> dict[str, Any]:
    """Check a case and fill in its defaults. Raises CaseError naming the key at fault."""
    if not isinstance(case, Mapping):
        raise CaseError("", f"a case is a mapping of sections, got {type(case).__name__}")
    out: dict[str, Any] = {}
    for key in case:
        if key not in SCHEMA and key not in TOP_LEVEL:
            raise CaseError(key, f"unknown section{nearest(key, [*SCHEMA, *TOP_LEVEL])}")
    for section, params in SCHEMA.items():
        given = case.get(section, {}) or {}
        if not isinstance(given, Mapping):
            raise CaseError(section, "expected a table of keys")
        for key in given:
            if key not in params:
                raise CaseError(f"{section}.{key}", f"unknown key{nearest(key, params)}")
        sec = {}
        for key, p in params.items():
            value = given.get(key, copy.deepcopy(p.default))
            sec[key] = check_value(f"{section}.{key}", p, value)
        out[section] = sec
    for key, p in TOP_LEVEL.items():
        out[key] = check_value(key, p, case.get(key, p.default))
    _check_consistency(out)
    return out


FLYER_KEYS = ("density", "youngs_modulus", "poisson_ratio")


def case_identity(resolved: dict[str, Any]) -> dict[str, Any]:
    """What a case's id hashes: the resolved case without the ``neutral`` keys that are at
    their default (keys added later whose default is what ran before they existed)."""
    return {section: section_identity(section, value) for section, value in resolved.items()}


def section_identity(section: str, value: Any) -> Any:
    """One section of :func:`case_identity` (a top-level value such as ``seed`` as it is)."""
    params = SCHEMA.get(section)
    if params is None or not isinstance(value, dict):
        return value
    return {
        k: v
        for k, v in value.items()
        if not (k in params and params[k].neutral and v == params[k].default)
    }


def foreign_flyer(case: dict[str, Any]) -> bool:
    """True when a resolved case's flyer is of another material than the target's (an elastic
    flyer: ``drive.material`` names one, or one of its keys is given)."""
    drv = case["drive"]
    return drv["kind"] == "flyer" and (
        drv["material"] != "target" or any(drv[k] is not None for k in FLYER_KEYS)
    )


def _check_drive_material(c: dict[str, Any]) -> None:
    drv = c["drive"]
    given = [k for k in FLYER_KEYS if drv[k] is not None]
    if drv["kind"] == "piston" and (drv["material"] != "target" or given):
        key = "drive.material" if drv["material"] != "target" else f"drive.{given[0]}"
        raise CaseError(
            key, 'a piston has no material (it moves the first row); use kind = "flyer"'
        )
    preset = c["material"]["preset"]
    if preset in PRESETS and not PRESETS[preset].brittle:
        raise CaseError(
            "material.preset",
            f"{preset!r} is a metal, which lsmstudy models only as an elastic flyer "
            f'(drive.material = "{preset}"): the lattice\'s brittle bonds are no model of a '
            "ductile target",
        )


# the lengths checked against the sample's size (unit slips), in SCHEMA's order: the first one
# too large is the one named. Listed once: the check runs for each of a study's cases
LENGTH_KEYS = tuple(
    (section, key)
    for section, params in SCHEMA.items()
    for key, p in params.items()
    if p.length and key != "particle_diameter"
)


def _check_consistency(c: dict[str, Any]) -> None:
    s = c["sample"]
    d = s["particle_diameter"]
    size = max(s["length"], s["width"])
    # unit slips first: a length far above the sample itself
    for section, key in LENGTH_KEYS:
        v = c[section][key]
        if isinstance(v, float) and v > 0:
            limit = 1.0 if section == "sample" else 10 * size
            if v > limit:
                raise CaseError(
                    f"{section}.{key}",
                    f"{v:g} m is larger than the whole "
                    f"scene allows ({limit:g} m){_unit_hint(v, limit)}",
                )
    if d > 0.25 * s["length"]:
        raise CaseError(
            "sample.particle_diameter",
            f"{d:g} m leaves fewer than 4 particles along the sample length {s['length']:g} m",
        )
    if s["width"] < 3 * d:
        raise CaseError(
            "sample.width", f"{s['width']:g} m is less than 3 particle diameters ({3 * d:g} m)"
        )
    _check_drive_material(c)
    if c["drive"]["kind"] == "flyer" and c["drive"]["thickness"] < 2 * d:
        raise CaseError(
            "drive.thickness",
            f"a flyer needs at least 2 particle diameters "
            f"({2 * d:g} m), got {c['drive']['thickness']:g} m",
        )
    v = c["voids"]
    if v["porosity"] > 0:
        if v["diameter"] < 2 * d:
            raise CaseError(
                "voids.diameter",
                f"{v['diameter']:g} m is under 2 particle "
                f"diameters ({2 * d:g} m): such a void removes at most one particle",
            )
        if v["diameter"] + 2 * d > s["width"] or v["diameter"] + 4 * d > s["length"]:
            raise CaseError(
                "voids.diameter",
                f"voids of {v['diameter']:g} m do not fit in a "
                f"{s['length']:g} m x {s['width']:g} m sample with one particle "
                f"ring around each{_unit_hint(v['diameter'], s['width'])}",
            )
    f = c["fracture"]
    if f["reference_diameter"] != AUTO and f["criterion"] != "griffith":
        raise CaseError(
            "fracture.reference_diameter",
            f"scales the griffith bond energy; criterion {f['criterion']!r} has none to scale "
            "(strain holds the failure strain at every d already). Remove the key or use "
            'criterion = "griffith"',
        )
    for key in ("tensile_fracture_energy", "shear_fracture_energy"):
        if c["material"][key] is not None and f["criterion"] != "griffith":
            raise CaseError(
                f"material.{key}",
                f"sets a griffith bond limit; criterion {f['criterion']!r} has one energy of "
                'its own. Remove the key or use criterion = "griffith"',
            )
    g = c["grains"]
    if 0 < g["size"] < 2 * d:
        raise CaseError("grains.size", f"{g['size']:g} m is under 2 particle diameters")
