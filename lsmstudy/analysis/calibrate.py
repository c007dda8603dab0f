"""``lsmstudy calibrate MATERIAL.toml``: fit the lattice's two failure energies to a material's
measured elastic limit and spall strength by virtual experiments (issue 19).

A material file names the material and its targets::

    [material]                      # the continuum constants (a preset or explicit keys)
    name = "alumina_lucalox"
    density = 3984.0
    youngs_modulus = 370e9
    poisson_ratio = 0.22
    fracture_energy = 30.0          # only where calibrate starts; it fits the two energies

    [calibrate]
    reference_diameter = 10e-6      # d at which the targets are met (the preset holds its
                                    # failure strains at every other d: the strength rule)
    tolerance = 0.02                # stop when every fitted target is within this
    max_rounds = 4
    ladder = 7                      # impacts per round of the elastic-limit ladder
    ladder_step = 0.02              # their spacing, relative to the predicted onset
    spall_stress_ratio = 2.5        # the spall test's impact stress / the spall target

    [calibrate.targets]             # Pa, m/s
    elastic_limit = 11.2e9
    spall_strength = 0.5e9
    longitudinal_speed = 10.9e3     # optional: compared, not fitted (E, nu, rho set it)

    [calibrate.sources]             # a citation for each target: printed and written
    elastic_limit = "Ahrens, Gust & Royce, J. Appl. Phys. 39, 4610 (1968)"

The virtual experiments, all on the dense regular lattice at ``reference_diameter``, in units of
that d (a periodic strip 4 d wide: a uniform dense scene's results do not depend on the width):

- **elastic-limit ladder**: a symmetric impact (a flyer of the target's material as thick as the
  sample) on a 60 d sample with an absorbing rear, run until the front has crossed it
  (``0.9 L / c_L``, before any release); the impact is elastic below the onset of shear failure
  and breaks the +-30 degree bonds behind the front above it. An impact has failed where most
  of those bonds broke in the second quarter of the depth (``bulk_damage``: past the impact
  face's transient, wholly behind the front). The lattice's elastic limit is ``rho c_L u_p``
  with ``u_p = v / 2`` at the midpoint of the bracketing pair;
- **spall test**: a 40 d flyer on a 120 d sample with a free rear, at the impact stress
  ``spall_stress_ratio`` times the target; the spall strength is ``rho c_L du / 2`` from the
  free-surface pullback (``run.failure``: the plateau, the pullback to the rebound). The
  acoustic form needs no correction here: the lattice is linear elastic up to its failure, so
  its release travels at c_L, the speed the spall pulse's front travels at (the
  Romanchenko-Stepanov type correction for an elastic-plastic release, c_b < c_L, is 1);
- **wave speed**: two elastic impacts (``criterion = "none"``) on 40 d and 80 d samples; c_L is
  the difference of the lengths over the difference of the free-surface arrival times (half the
  plateau), so that the front's rise cancels.

The fit: round 0 takes the energies of the closed forms (``model.strength``) at the targets;
each round runs the ladder and the spall test, and the next round's energies are the closed
forms' at ``target / k``, where ``k`` is the round's measured value over its closed form (the
lattice's dynamic factor: the damped front's overshoot, the pullback's smoothing). It stops when
both are within ``tolerance`` of their targets (or after ``max_rounds``). Every case is a case
of the study platform (its file, its id, resume): a killed calibration run again repeats no
finished case, and reaches the same energies.

Writes ``<output>/calibrate/``: ``preset.toml`` (the calibrated ``[material]`` and its
reference diameter), ``calibration.json`` (every round, every case), ``calibration.md`` (the
table: lattice against target against source, with the error of each) and ``fit.png``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lsmstudy.model.case import CaseError, resolve_case
from lsmstudy.model.materials import MaterialError, springs
from lsmstudy.model.scene import target_material
from lsmstudy.model.strength import energies_for, fracture_energies, strengths
from lsmstudy.study.header import StudyError, read_file, read_header

#: the sizes of the virtual experiments, in particle diameters
LADDER_LENGTH = 60
SPALL_LENGTH = 120
SPALL_FLYER = 40
SPEED_LENGTHS = (40, 80)
STRIP_WIDTH = 4
#: a ladder impact has failed when this share of the bonds has broken in the second quarter
#: of the sample's depth (``bulk_damage``): most of the +-30 degree bonds (2/3 of all) there
FAILED_DAMAGE = 0.2
#: the depth window of a ladder's verdict, in units of the sample length: behind the impact
#: face's transient (the first slab starts to break in shear some 18 % below the bulk's onset:
#: the contact of flyer and target loads it with a sharper front than the lattice carries on)
#: and wholly
#: behind the front when the run ends at 0.9 L / c_L
BULK_WINDOW = (0.25, 0.5)

CALIBRATE_KEYS = {
    "reference_diameter": (float, 10e-6),
    "tolerance": (float, 0.02),
    "max_rounds": (int, 4),
    "ladder": (int, 7),
    "ladder_step": (float, 0.02),
    "spall_stress_ratio": (float, 2.5),
    "targets": (dict, None),
    "sources": (dict, {}),
}
TARGETS = {
    "elastic_limit": ("Pa", "elastic limit (HEL): onset of shear failure in uniaxial strain"),
    "spall_strength": ("Pa", "spall strength from the free-surface pullback"),
    "longitudinal_speed": ("m/s", "longitudinal wave speed c_L"),
    "shear_speed": ("m/s", "shear wave speed c_S"),
}
FITTED = ("elastic_limit", "spall_strength")
#: the first spall round's tensile energies, as factors of the closed form's start
SPALL_START = (0.5, 0.7, 1.0, 1.4, 2.0)


class CalibrateError(StudyError):
    """A material file that cannot be calibrated: names the file and the key."""


@dataclass
class Plan:
    """A material file read and checked."""

    path: Path
    text: str
    name: str
    output: Path
    material: dict  # the [material] section as given
    options: dict
    targets: dict
    sources: dict


def load(path: str | Path) -> Plan:
    """Read and check a material file (see the module's docstring)."""
    path, text, data = read_file(path)
    unknown = set(data) - {"material", "calibrate", "study"}
    if unknown:
        raise CalibrateError(
            path,
            sorted(unknown)[0],
            "unknown section (a material file has [material], [calibrate] and optionally [study])",
        )
    if "material" not in data or "calibrate" not in data:
        raise CalibrateError(path, "", "a material file needs a [material] and a [calibrate]")
    spec = dict(data["calibrate"])
    opts = {}
    for key in spec:
        if key not in CALIBRATE_KEYS:
            raise CalibrateError(path, f"calibrate.{key}", f"unknown key; known: "
                                 f"{', '.join(CALIBRATE_KEYS)}")  # fmt: skip
    for key, (kind, default) in CALIBRATE_KEYS.items():
        v = spec.get(key, default)
        if v is None:
            raise CalibrateError(path, f"calibrate.{key}", "is required")
        if kind is float and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if not isinstance(v, kind) or isinstance(v, bool):
            raise CalibrateError(path, f"calibrate.{key}", f"expected a {kind.__name__}, got {v!r}")
        if kind in (float, int) and not v > 0:
            raise CalibrateError(path, f"calibrate.{key}", f"must be > 0, got {v!r}")
        opts[key] = v
    if opts["ladder"] < 3:
        raise CalibrateError(path, "calibrate.ladder", "a ladder needs at least 3 impacts")
    targets = {}
    for key, v in opts.pop("targets").items():
        if key not in TARGETS:
            raise CalibrateError(path, f"calibrate.targets.{key}", f"unknown target; known: "
                                 f"{', '.join(TARGETS)}")  # fmt: skip
        if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
            raise CalibrateError(
                path, f"calibrate.targets.{key}", f"expected a number > 0, got {v!r}"
            )
        targets[key] = float(v)
    for key in FITTED:
        if key not in targets:
            raise CalibrateError(path, f"calibrate.targets.{key}", "is required (it is fitted)")
    sources = {str(k): str(v) for k, v in opts.pop("sources").items()}
    name, output = read_header(path, data)
    plan = Plan(path, text, name, output, dict(data["material"]), opts, targets, sources)
    # the material must make a lattice, and the two targets must be reachable at d_ref
    try:
        spr = plan_springs(plan)
    except (CaseError, MaterialError) as exc:
        key = getattr(exc, "key", "material")
        raise CalibrateError(path, key, getattr(exc, "message", str(exc))) from None
    try:
        energies_for(targets["elastic_limit"], targets["spall_strength"], spr)
    except ValueError as exc:
        raise CalibrateError(path, "calibrate.targets.spall_strength", str(exc)) from None
    impact = opts["spall_stress_ratio"] * targets["spall_strength"]
    if impact >= targets["elastic_limit"]:
        raise CalibrateError(
            path, "calibrate.spall_stress_ratio",
            f"the spall test's impact stress ({impact / 1e9:.3g} GPa) must stay below the elastic "
            f"limit ({targets['elastic_limit'] / 1e9:.3g} GPa)",
        )  # fmt: skip
    return plan


def _base_case(plan: Plan, d: float | None = None) -> dict:
    """The material at particle diameter d (default the reference one), its energies defined
    at the reference diameter (the strength rule)."""
    mat = {k: v for k, v in plan.material.items() if k not in ("reference_diameter",)}
    return {
        "material": mat,
        "sample": {"particle_diameter": d or plan.options["reference_diameter"]},
        "fracture": {"reference_diameter": plan.options["reference_diameter"]},
        "seed": 0,
    }


def plan_springs(plan: Plan):
    """The lattice constants of the material at the reference diameter."""
    d = plan.options["reference_diameter"]
    case = _base_case(plan)
    case["sample"].update(length=LADDER_LENGTH * d, width=STRIP_WIDTH * d)
    resolved = resolve_case(case)
    return springs(target_material(resolved), d, resolved["material"]["plane"])


def _with_energies(plan: Plan, e_n: float, e_s: float, d: float | None = None) -> dict:
    case = _base_case(plan, d)
    g_t, g_s = fracture_energies(e_n, e_s, plan.options["reference_diameter"])
    case["material"].update(tensile_fracture_energy=g_t, shear_fracture_energy=g_s)
    return case


def ladder_case(plan, e_n, e_s, velocity: float, c_l: float, d: float | None = None) -> dict:
    """An elastic-limit impact; ``d`` another particle diameter (the same sample in metres)."""
    d_ref = plan.options["reference_diameter"]
    case = _with_energies(plan, e_n, e_s, d)
    length = LADDER_LENGTH * d_ref
    case["sample"].update(length=length, width=STRIP_WIDTH * (d or d_ref), rear="absorbing")
    case["drive"] = {"kind": "flyer", "velocity": float(velocity), "thickness": length}
    case["numerics"] = {"end_time": 0.9 * length / c_l}
    return case


def spall_case(plan, e_n, e_s, velocity: float, d: float | None = None) -> dict:
    """A spall test; ``d`` another particle diameter (the same sample in metres)."""
    d_ref = plan.options["reference_diameter"]
    case = _with_energies(plan, e_n, e_s, d)
    w = STRIP_WIDTH * (d or d_ref)
    case["sample"].update(length=SPALL_LENGTH * d_ref, width=w, rear="free")
    case["drive"] = {
        "kind": "flyer", "velocity": float(velocity), "thickness": SPALL_FLYER * d_ref
    }  # fmt: skip
    # the pullback's dip depends on when, within a lattice transit, a row breaks: sampled every
    # 1/400 of the record, as the fit (docs/calibration.md) was made, not at the auto interval's
    # floor of one transit (issue 22), over the whole run
    from lsmstudy.analysis.converge.plan import record_time

    case.setdefault("outputs", {})["output_interval"] = record_time(resolve_case(case))[0] / 400
    return case


def speed_case(plan: Plan, n_lengths: int, velocity: float, c_l: float) -> dict:
    d = plan.options["reference_diameter"]
    case = _base_case(plan)
    length = n_lengths * d
    case["sample"].update(length=length, width=STRIP_WIDTH * d, rear="free")
    case["fracture"] = {"criterion": "none"}
    case["drive"] = {"kind": "flyer", "velocity": float(velocity), "thickness": length}
    case["numerics"] = {"end_time": 1.6 * length / c_l}
    return case


def impact_velocity(stress: float, spr) -> float:
    """The symmetric-impact velocity of elastic stress ``stress``: v = 2 stress / (rho c_L)."""
    return 2.0 * stress / (density(spr) * spr.c_l)


def density(spr) -> float:
    return spr.mass / (math.sqrt(3.0) / 2.0 * spr.d**2)


def _study(plan: Plan, cases: list[tuple[str, dict]]):
    """A Study of these cases on the platform (``<output>/cases``, resume, the lock)."""
    from lsmstudy.study.spec import CaseSet

    found = CaseSet(plan.path, CalibrateError)
    for label, case in cases:
        found.add(case, {"calibrate": label}, f"in {label}")
    return found.study(plan.text, plan.name, plan.output)


def run_cases(plan: Plan, cases: list[tuple[str, dict]], workers=None, threads=None, echo=print):
    """Run these (label, case) pairs on the platform; returns {label: case file}."""
    from lsmstudy.study.provenance import failure_line
    from lsmstudy.study.runner import run_study
    from lsmstudy.study.spec import case_id

    study = _study(plan, cases)
    summary = run_study(study, workers=workers, threads=threads or 1, echo=echo)
    if summary.interrupted:
        raise KeyboardInterrupt
    if summary.failed:
        cid = summary.failed[0]
        status, first = failure_line(study, cid)
        raise CalibrateError(plan.path, "", f"case {cid} failed ({status}): {first}")
    return {label: study.case_file(case_id(resolve_case(case))) for label, case in cases}


def _read(path: Path):
    from lsmstudy.run.dataset import open_dataset

    return open_dataset(path)


def ladder_onset(results: list[tuple[float, bool]]) -> tuple[float, float]:
    """(lowest failed velocity, highest intact velocity below it) of a ladder's (v, failed)
    results; raises ValueError where the ladder does not bracket the onset."""
    results = sorted(results)
    failed = [v for v, f in results if f]
    if not failed:
        raise ValueError("no impact of the ladder failed: the onset is above it")
    lowest = failed[0]
    intact = [v for v, f in results if not f and v < lowest]
    if not intact:
        raise ValueError("every impact of the ladder failed: the onset is below it")
    return lowest, intact[-1]


def bulk_damage(ds) -> float:
    """Broken share of the bonds in the slabs whose centres lie in BULK_WINDOW of the depth,
    at the end of a ladder impact."""
    depth = np.asarray(ds["depth"].values, float) / float(ds["sample_length"].values)
    prof = np.asarray(ds["damage_profile"].values, float)
    prof = prof[-1] if prof.ndim > 1 else prof
    inside = (depth >= BULK_WINDOW[0]) & (depth <= BULK_WINDOW[1])
    return float(prof[inside].mean())


def arrival_time(ds) -> float:
    """Time at which the free-surface velocity first reaches half its plateau (the impact
    velocity of a symmetric elastic impact), interpolated between samples (s)."""
    t = np.asarray(ds["time"].values, float)
    u = np.asarray(ds["free_surface_velocity"].values, float)
    half = 0.5 * float(ds.attrs["case.drive.velocity"])
    above = np.flatnonzero(u >= half)
    if above.size == 0 or above[0] == 0:
        return math.nan
    i = above[0]
    return float(t[i - 1] + (half - u[i - 1]) * (t[i] - t[i - 1]) / (u[i] - u[i - 1]))


def _ladder_round(plan, spr, e_n, e_s, tag, workers, threads, echo, d=None, centre=None) -> dict:
    """One elastic-limit ladder about the closed form's onset: its impacts and verdict."""
    rho, c_l = density(spr), spr.c_l
    opts = plan.options
    closed_h, _ = strengths(e_n, e_s, spr)
    v_on = impact_velocity(closed_h if centre is None else centre, spr)
    n = opts["ladder"]
    steps = (np.arange(n) - (n - 1) / 2) * opts["ladder_step"]
    ladder = [(f"{tag} ladder {v_on * (1 + s):.2f} m/s", v_on * (1 + s)) for s in steps]
    cases = [(lbl, ladder_case(plan, e_n, e_s, v, c_l, d)) for lbl, v in ladder]
    files = run_cases(plan, cases, workers, threads, echo)
    impacts = []
    for lbl, v in ladder:
        dmg = bulk_damage(_read(files[lbl]))
        impacts.append({"velocity": v, "damage": dmg, "failed": dmg > FAILED_DAMAGE})
    try:
        v_fail, v_ok = ladder_onset([(m["velocity"], m["failed"]) for m in impacts])
    except ValueError as exc:
        raise CalibrateError(
            plan.path, "calibrate.ladder_step",
            f"{tag}: {exc} (impacts {ladder[0][1]:.1f} to {ladder[-1][1]:.1f} m/s); widen the "
            "ladder (more impacts or a larger step)",
        ) from None  # fmt: skip
    return {
        "closed": closed_h,
        "impacts": impacts,
        "value": rho * c_l * 0.5 * (v_fail + v_ok) / 2.0,
        "bracket": (rho * c_l * v_ok / 2.0, rho * c_l * v_fail / 2.0),
    }


def _spall_points(plan, spr, e_s, g_ts, tag, workers, threads, echo, d=None) -> list[dict]:
    """Spall tests at these tensile energies (J/m2), E_s* fixed."""
    d_ref = plan.options["reference_diameter"]
    v_sp = impact_velocity(plan.options["spall_stress_ratio"] * plan.targets["spall_strength"], spr)
    cases = [
        (f"{tag} spall G_t {g:.5g}", spall_case(plan, g * d_ref / 2, e_s, v_sp, d)) for g in g_ts
    ]
    files = run_cases(plan, cases, workers, threads, echo)
    out = []
    for (lbl, _), g in zip(cases, g_ts, strict=True):
        ds = _read(files[lbl])
        value = float(ds["spall_strength"].values)
        out.append({
            "tensile_fracture_energy": g, "velocity": v_sp, "spall_strength": value,
            "closed": strengths(g * d_ref / 2, e_s, spr)[1], "why": ds.attrs.get("spall", ""),
        })  # fmt: skip
    return out


def _next_energies(points: list[dict], target: float, n: int) -> list[float]:
    """The next ``n`` tensile energies of the spall fit: inside the tightest bracket of the
    target (log-linear interpolation, then points spread across the bracket for n > 1)."""
    ok = sorted((p["tensile_fracture_energy"], p["spall_strength"]) for p in points
                if math.isfinite(p["spall_strength"]))  # fmt: skip
    below = [(g, v) for g, v in ok if v < target]
    above = [(g, v) for g, v in ok if v >= target]
    if not below or not above:
        return []
    (g0, v0), (g1, v1) = max(below), min(above)
    if g0 > g1:  # not monotone here: search the pair of neighbours that straddles the target
        pairs = [
            (a, b)
            for a, b in zip(ok, ok[1:], strict=False)
            if (a[1] - target) * (b[1] - target) <= 0
        ]
        (g0, v0), (g1, v1) = pairs[0]
    x0, x1 = math.log(g0), math.log(g1)
    f = (math.log(target) - math.log(v0)) / (math.log(v1) - math.log(v0))
    x = x0 + f * (x1 - x0)
    if n == 1:
        return [math.exp(x)]
    # n points: the interpolant and others evenly between it and the bracket's ends
    xs = sorted({x, *np.linspace(x0, x1, n + 2)[1:-1][: n - 1]})
    return [math.exp(v) for v in xs[:n]]


def first_round(plan: Plan) -> list[tuple[str, dict]]:
    """The (label, case) pairs of a calibration's first round, known before anything runs: the
    two wave-speed impacts, the elastic-limit ladder about the closed form's onset and the five
    spall tests about the closed form's tensile energy (as :func:`calibrate` makes them; its
    spall tests take the shear energy the ladder ends at, which moves their ids, not their
    size)."""
    spr = plan_springs(plan)
    t, opts, d = plan.targets, plan.options, plan.options["reference_diameter"]
    v_el = impact_velocity(0.2 * t["spall_strength"], spr)
    cases = [(f"speed L={n}d", speed_case(plan, n, v_el, spr.c_l)) for n in SPEED_LENGTHS]
    e_n, e_s = energies_for(t["elastic_limit"], t["spall_strength"], spr)
    v_on = impact_velocity(strengths(e_n, e_s, spr)[0], spr)
    steps = (np.arange(opts["ladder"]) - (opts["ladder"] - 1) / 2) * opts["ladder_step"]
    for s in steps:
        v = v_on * (1 + s)
        cases.append((f"ladder {v:.2f} m/s", ladder_case(plan, e_n, e_s, v, spr.c_l)))
    g0 = 2 * energies_for(t["elastic_limit"], t["spall_strength"] / 0.6, spr)[0] / d
    v_sp = impact_velocity(opts["spall_stress_ratio"] * t["spall_strength"], spr)
    for f in SPALL_START:
        cases.append((f"spall G_t {g0 * f:.5g}", spall_case(plan, g0 * f * d / 2, e_s, v_sp)))
    return cases


def estimate(plan: Plan) -> dict:
    """What a calibration will cost, before it starts: its first round's cases and their
    estimated core-seconds (``study.cost``, the estimate of ``lsmstudy plan``), and the most
    cases its rounds can add (``max_rounds - 1`` more ladders and the final one, ``2 max_rounds
    - 1`` spall rounds of two tests), costed at the first round's mean per stage."""
    from lsmstudy.study.cost import case_cost, describe_cases

    cases = first_round(plan)
    study = _study(plan, cases)

    def where(c, exc):
        return CalibrateError(plan.path, exc.key, f"{exc.message} (in {c.swept['calibrate']})")

    costs = {cid: case_cost(sz) for cid, sz in describe_cases(study.cases, where).items()}
    by_label = {c.swept["calibrate"]: costs[c.id] for c in study.cases}
    stage = {
        s: [v for lbl, v in by_label.items() if lbl.startswith(s)]
        for s in ("speed", "ladder", "spall")
    }
    mean = {s: sum(v) / len(v) for s, v in stage.items() if v}
    rounds = plan.options["max_rounds"]
    # the ladder's other rounds and its final one; the spall fit's 2 R - 1 rounds of two tests
    more_ladders = rounds * plan.options["ladder"]
    more_spall = 2 * (2 * rounds - 1)
    first = sum(by_label.values())
    return {
        "cases": len(study.cases),
        "first_round": first,
        "stages": {s: (len(v), sum(v)) for s, v in stage.items()},
        "most_cases": len(study.cases) + more_ladders + more_spall,
        "most": first + more_ladders * mean["ladder"] + more_spall * mean["spall"],
    }


def calibrate(plan: Plan, workers=None, threads=None, echo=print) -> dict:
    """Run the stages (resumable) and return the result (what ``report`` writes)."""
    spr = plan_springs(plan)
    rho, c_l = density(spr), spr.c_l
    t = plan.targets
    opts = plan.options
    d = opts["reference_diameter"]
    tol_h = max(opts["tolerance"], opts["ladder_step"] / 2)
    # the wave speed: elastic, two lengths
    v_el = impact_velocity(0.2 * t["spall_strength"], spr)
    speed = [(f"speed L={n}d", speed_case(plan, n, v_el, c_l)) for n in SPEED_LENGTHS]
    files = run_cases(plan, speed, workers, threads, echo)
    arrivals = [arrival_time(_read(files[label])) for label, _ in speed]
    c_l_measured = (SPEED_LENGTHS[1] - SPEED_LENGTHS[0]) * d / (arrivals[1] - arrivals[0])

    # stage A: E_s* from the elastic-limit ladder (E_n* plays no part in uniaxial compression)
    e_n, e_s = energies_for(t["elastic_limit"], t["spall_strength"], spr)
    ladders = []
    for r in range(opts["max_rounds"]):
        lad = _ladder_round(plan, spr, e_n, e_s, f"elastic limit {r}", workers, threads, echo)
        lad["shear_fracture_energy"] = 2 * e_s / d
        ladders.append(lad)
        err = lad["value"] / t["elastic_limit"] - 1
        echo(f"elastic limit, round {r}: G_s {2 * e_s / d:.4g} J/m2 -> {lad['value'] / 1e9:.3f} "
             f"GPa ({err:+.1%}; closed form {lad['closed'] / 1e9:.3f})")  # fmt: skip
        if abs(err) <= tol_h:
            break
        # the closed form's E_s* at the target over the lattice's dynamic factor
        e_s = e_s * (t["elastic_limit"] / lad["value"]) ** 2
    # stage B: E_n* from the spall test, E_s* fixed (a deterministic function of E_n*, with
    # wiggles of the discrete lattice: a bracket, then interpolation inside it)
    g_start = 2 * energies_for(t["elastic_limit"], t["spall_strength"] / 0.6, spr)[0] / d
    points = _spall_points(
        plan, spr, e_s, [g_start * f for f in SPALL_START], "spall 0", workers,
        threads, echo,
    )  # fmt: skip
    n_points = 2  # per round, whatever the workers: the fit does not depend on --workers
    for r in range(1, 2 * opts["max_rounds"]):
        best = min(points, key=lambda p: abs(p["spall_strength"] / t["spall_strength"] - 1)
                   if math.isfinite(p["spall_strength"]) else math.inf)  # fmt: skip
        err = best["spall_strength"] / t["spall_strength"] - 1
        echo(f"spall, round {r - 1}: best G_t {best['tensile_fracture_energy']:.4g} J/m2 -> "
             f"{best['spall_strength'] / 1e9:.3f} GPa ({err:+.1%})")  # fmt: skip
        if abs(err) <= opts["tolerance"]:
            break
        nxt = _next_energies(points, t["spall_strength"], n_points)
        if not nxt:
            raise CalibrateError(
                plan.path, "calibrate.targets.spall_strength",
                "the spall tests do not bracket the target: "
                + ", ".join(f"G_t {p['tensile_fracture_energy']:.3g} -> "
                            f"{p['spall_strength'] / 1e9:.3g} GPa" for p in points),
            )  # fmt: skip
        points += _spall_points(plan, spr, e_s, nxt, f"spall {r}", workers, threads, echo)
    best = min(points, key=lambda p: abs(p["spall_strength"] / t["spall_strength"] - 1)
               if math.isfinite(p["spall_strength"]) else math.inf)  # fmt: skip
    e_n = best["tensile_fracture_energy"] * d / 2
    # stage C: the elastic limit again, with the final pair
    final = _ladder_round(plan, spr, e_n, e_s, "final", workers, threads, echo)
    final["shear_fracture_energy"] = 2 * e_s / d
    hel = final["value"]
    converged = (
        abs(hel / t["elastic_limit"] - 1) <= tol_h
        and abs(best["spall_strength"] / t["spall_strength"] - 1) <= opts["tolerance"]
    )
    return {
        "material": plan.material,
        "reference_diameter": d,
        "targets": t,
        "sources": plan.sources,
        "lattice": {
            "elastic_limit": hel,
            "spall_strength": best["spall_strength"],
            "longitudinal_speed": c_l_measured,
            "shear_speed": spr.c_s,
        },
        "elastic_limit_bracket": final["bracket"],
        "closed_forms": dict(
            zip(("elastic_limit", "tensile_strength"), strengths(e_n, e_s, spr), strict=True)
        ),  # fmt: skip
        "springs_c_l": c_l,
        "density": rho,
        "arrivals": arrivals,
        "ladders": ladders,
        "final_ladder": final,
        "spall_points": points,
        "converged": converged,
        "tensile_fracture_energy": 2 * e_n / d,
        "shear_fracture_energy": 2 * e_s / d,
        "tolerance": {"elastic_limit": tol_h, "spall_strength": opts["tolerance"]},
    }


def check_diameters(plan: Plan, result: dict, diameters, workers=None, threads=None, echo=print):
    """The fitted preset's virtual experiments at other particle diameters (the same samples
    in metres, the energies held by the strength rule): its elastic limit (a ladder about the
    reference's onset) and its spall strength at each d. Adds ``result["checks"]``."""
    spr = plan_springs(plan)
    d_ref = plan.options["reference_diameter"]
    e_n = result["tensile_fracture_energy"] * d_ref / 2
    e_s = result["shear_fracture_energy"] * d_ref / 2
    checks = []
    for d in diameters:
        lad = _ladder_round(plan, spr, e_n, e_s, f"d = {d:g}", workers, threads, echo, d=d,
                            centre=result["lattice"]["elastic_limit"])  # fmt: skip
        sp = _spall_points(plan, spr, e_s, [result["tensile_fracture_energy"]], f"d = {d:g}",
                           workers, threads, echo, d=d)[0]  # fmt: skip
        checks.append({
            "diameter": d, "elastic_limit": lad["value"], "elastic_limit_bracket": lad["bracket"],
            "spall_strength": sp["spall_strength"], "impacts": lad["impacts"],
        })  # fmt: skip
        echo(f"d = {d * 1e6:g} um: elastic limit {lad['value'] / 1e9:.3f} GPa, spall strength "
             f"{sp['spall_strength'] / 1e9:.3f} GPa")  # fmt: skip
    result["checks"] = checks
    return checks


HOW = {
    "elastic_limit": "plate-impact ladder (onset of shear failure)",
    "spall_strength": "spall test (free-surface pullback)",
    "longitudinal_speed": "time of flight, two lengths",
    "shear_speed": "the springs' long-wave c_S (no virtual experiment: a plate impact has none)",
}


def table(result: dict) -> list[dict]:
    """One row per target: quantity, lattice, target, error, how, source."""
    rows = []
    for key, (unit, what) in TARGETS.items():
        lat = result["lattice"][key]
        tgt = result["targets"].get(key)
        rows.append({
            "quantity": what, "key": key, "unit": unit, "lattice": lat, "target": tgt,
            "error": (lat / tgt - 1.0) if tgt else math.nan,
            "fitted": key in FITTED, "how": HOW[key],
            "source": result["sources"].get(key, "" if tgt else "(no target)"),
        })  # fmt: skip
    return rows


def _fmt(v: float | None, unit: str) -> str:
    if v is None or not math.isfinite(v):
        return "-"
    return f"{v / 1e9:.3f} GPa" if unit == "Pa" else f"{v / 1e3:.3f} km/s"


def markdown(result: dict) -> str:
    d = result["reference_diameter"]
    lines = [
        f"# Calibration of {result['material'].get('name', result['material'].get('preset', '?'))}"
        f" at d = {d * 1e6:g} um",
        "",
        "| quantity | lattice | target | error | how | source |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for row in table(result):
        err = f"{row['error']:+.1%}" if math.isfinite(row["error"]) else "-"
        fit = " (fitted)" if row["fitted"] else ""
        lines.append(
            f"| {row['quantity']}{fit} | {_fmt(row['lattice'], row['unit'])} | "
            f"{_fmt(row['target'], row['unit'])} | {err} | {row['how']} | {row['source']} |"
        )
    others = {k: v for k, v in result["sources"].items() if k not in TARGETS}
    if others:
        lines += ["", "Sources of the material's constants:", ""]
        lines += [f"- `{k}`: {v}" for k, v in others.items()]
    lo, hi = result["elastic_limit_bracket"]
    cf = result["closed_forms"]
    lines += [
        "",
        f"Fitted: `tensile_fracture_energy = {result['tensile_fracture_energy']:.5g}`, "
        f"`shear_fracture_energy = {result['shear_fracture_energy']:.5g}` (J/m2) at "
        f"`reference_diameter = {d:g}` m"
        f"{'' if result['converged'] else ' (NOT within the tolerance: see the rounds)'}. "
        f"The final ladder brackets the elastic limit between {lo / 1e9:.3f} and "
        f"{hi / 1e9:.3f} GPa; the closed forms of these energies give "
        f"{cf['elastic_limit'] / 1e9:.3f} GPa (shear failure) and "
        f"{cf['tensile_strength'] / 1e9:.3f} GPa (tension).",
        "",
        "Elastic-limit ladders (E_s* fitted first; E_n* plays no part in uniaxial compression):",
        "",
        "| round | G_s (J/m2) | closed form | ladder |",
        "| --- | --- | --- | --- |",
    ]
    for r, lad in enumerate([*result["ladders"], result["final_ladder"]]):
        name = "final" if r == len(result["ladders"]) else str(r)
        lines.append(
            f"| {name} | {lad['shear_fracture_energy']:.4g} | {lad['closed'] / 1e9:.3f} GPa | "
            f"{lad['value'] / 1e9:.3f} GPa |"
        )
    lines += [
        "",
        "Spall tests (E_s* fixed; in the order run):",
        "",
        "| G_t (J/m2) | closed-form tension | pullback spall strength | pullback / closed form |",
        "| --- | --- | --- | --- |",
    ]
    for p in result["spall_points"]:
        lines.append(
            f"| {p['tensile_fracture_energy']:.4g} | {p['closed'] / 1e9:.3f} GPa | "
            f"{p['spall_strength'] / 1e9:.3f} GPa | {p['spall_strength'] / p['closed']:.2f} |"
        )
    if result.get("checks"):
        lines += [
            "",
            "The fitted preset at other particle diameters (the same samples in metres; the "
            "strength rule holds the failure strains):",
            "",
            "| d (um) | elastic limit (ladder) | change | spall strength (pullback) | change |",
            "| --- | --- | --- | --- | --- |",
            f"| {d * 1e6:g} (fit) | {result['lattice']['elastic_limit'] / 1e9:.3f} GPa | - | "
            f"{result['lattice']['spall_strength'] / 1e9:.3f} GPa | - |",
        ]
        for c in result["checks"]:
            dh = c["elastic_limit"] / result["lattice"]["elastic_limit"] - 1
            dt = c["spall_strength"] / result["lattice"]["spall_strength"] - 1
            lines.append(
                f"| {c['diameter'] * 1e6:g} | {c['elastic_limit'] / 1e9:.3f} GPa | {dh:+.1%} | "
                f"{c['spall_strength'] / 1e9:.3f} GPa | {dt:+.1%} |"
            )
    return "\n".join(lines) + "\n"


def preset_toml(result: dict) -> str:
    mat = dict(result["material"])
    mat.pop("fracture_energy", None)
    mat["tensile_fracture_energy"] = result["tensile_fracture_energy"]
    mat["shear_fracture_energy"] = result["shear_fracture_energy"]
    mat["fracture_energy"] = result["tensile_fracture_energy"]
    lines = [
        "# written by lsmstudy calibrate: paste into a study file",
        "[material]",
    ]
    for k, v in mat.items():
        lines.append(f"{k} = {json.dumps(v) if isinstance(v, str) else repr(v)}")
    lines += ["", "[fracture]", f"reference_diameter = {result['reference_diameter']!r}"]
    return "\n".join(lines) + "\n"


def plot(result: dict, path: Path) -> Path:
    """fit.png: each round's ladder (damage against impact velocity, the target's velocity
    marked) and each round's errors against the targets."""
    from lsmstudy.analysis.plotting import pyplot, save

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    ax = axes[0]
    rho_cl = result["density"] * result["springs_c_l"]
    ladders = [*result["ladders"], result["final_ladder"]]
    for r, lad in enumerate(ladders):
        v = [m["velocity"] for m in lad["impacts"]]
        dmg = [m["damage"] for m in lad["impacts"]]
        name = "final" if r == len(ladders) - 1 else f"round {r}"
        ax.plot(v, dmg, "o-", ms=4, label=f"{name}: G_s {lad['shear_fracture_energy']:.3g} J/m2")
    tgt = result["targets"]["elastic_limit"]
    ax.axvline(
        2 * tgt / rho_cl, color="k", ls=":", label=f"impact at the target HEL ({tgt / 1e9:.2f} GPa)"
    )
    ax.axhline(FAILED_DAMAGE, color="0.6", lw=0.8, ls="--", label="failed above this")
    ax.set_xlabel("impact velocity (m/s)")
    ax.set_ylabel("broken share of bonds, 0.25-0.5 L deep")
    ax.set_title("elastic-limit ladders (symmetric impact, absorbing rear)", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    ax = axes[1]
    pts = sorted(result["spall_points"], key=lambda p: p["tensile_fracture_energy"])
    g = [p["tensile_fracture_energy"] for p in pts]
    ax.plot(g, [p["spall_strength"] / 1e9 for p in pts], "s-", label="pullback spall strength")
    ax.plot(g, [p["closed"] / 1e9 for p in pts], "--", color="0.5", label="closed-form tension")
    st = result["targets"]["spall_strength"]
    ax.axhspan(0.95 * st / 1e9, 1.05 * st / 1e9, color="0.9", label="target +-5 %")
    ax.axvline(result["tensile_fracture_energy"], color="k", ls=":", label="fitted G_t")
    ax.set_xscale("log")
    ax.set_xlabel("tensile failure energy G_t (J/m2)")
    ax.set_ylabel("GPa")
    ax.set_title(f"spall tests (G_s {result['shear_fracture_energy']:.3g} J/m2)", fontsize=10)
    ax.legend(fontsize=7)
    fig.suptitle(f"calibration at d = {result['reference_diameter'] * 1e6:g} um", fontsize=11)
    fig.tight_layout()
    return save(fig, path, plt)


def report(plan: Plan, result: dict, echo=print) -> Path:
    from lsmstudy.run.files import atomic_text

    out = plan.output / "calibrate"
    out.mkdir(parents=True, exist_ok=True)
    atomic_text(out / "calibration.json", json.dumps(result, indent=1, default=float) + "\n")
    atomic_text(out / "calibration.md", markdown(result))
    atomic_text(out / "preset.toml", preset_toml(result))
    plot(result, out / "fit.png")
    echo(markdown(result))
    echo(f"wrote {out}/preset.toml, calibration.md, calibration.json, fit.png")
    return out
