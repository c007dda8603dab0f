"""The run's clock (MODEL.md section 7): the time step and its stability limit, the
free-surface record's duration, the settled end's window and cap, and the output interval."""

from __future__ import annotations

import math
from dataclasses import dataclass

from lsmstudy.model.case import AUTO, CaseError
from lsmstudy.model.flyer import interface_stiffness
from lsmstudy.model.materials import Springs
from lsmstudy.model.stability import flyer_time_step_factor, max_time_step_factor


class TimeStepError(CaseError):
    """A time-step factor above the lattice's stability limit."""


def record_duration(
    length: float, flyer_length: float, c_l: float, c_flyer: float | None = None
) -> float:
    """The free-surface record's time (s): a flyer's arrival L / c_L, its plateau 2 L_f / c_L,f
    and as long again for the release; a piston's arrival and as long again. ``c_flyer``: a flyer
    of another material's c_L (None: the target's; the expression is then the one results were
    made with, to the bit)."""
    if not flyer_length:
        return 2 * length / c_l
    if c_flyer is None:
        return (length + 4 * flyer_length) / c_l
    return length / c_l + 4 * flyer_length / c_flyer


# the auto output interval's samples over the free-surface record (or an explicit end time)
SAMPLES_PER_RECORD = 400


def auto_output_interval(record: float, d: float, c_l: float) -> float:
    """The auto output interval (s): 1/400 of the record (or of an explicit end time), never
    finer than one lattice transit d / c_L (issue 22's decision). A tiny scene's record is only
    some 70 transits long, and 1/400 of it sampled every 2 steps at C = 0.1; what the floor
    costs the record is measured in docs/accuracy.md ("The sampling floor")."""
    return max(record / SAMPLES_PER_RECORD, d / c_l)


@dataclass(frozen=True)
class Clock:
    """The run's times (s): the time step, its stability limit as a factor, the earliest and
    latest end, the settling window and the output interval."""

    dt: float
    max_time_step_factor: float
    end_time: float  # explicit: the end; auto: the earliest end (the free-surface record's)
    max_end_time: float  # explicit: = end_time; auto: the cap
    settle_window: float
    output_interval: float
    auto_end: bool
    # an auto end with the auto interval: after the record, samples only at the end-state checks
    sparse_settling: bool = False


def time_step_limit(
    spr: Springs, rotation: bool, damping_ratio: float, flyer: Springs | None = None
) -> tuple[float, str]:
    """(the largest stable time_step_factor C, what bounds it): the target's lattice alone
    (``stability.max_time_step_factor``), or with a flyer of another material the smallest of
    its three limits (``stability.flyer_time_step_factor``)."""
    if flyer is None:
        return max_time_step_factor(spr, rotation, damping_ratio), "this lattice"
    c_max, which = flyer_time_step_factor(
        spr, flyer, interface_stiffness(flyer.k_n, spr.k_n), rotation, damping_ratio
    )
    where = {
        "target": "the target's lattice",
        "flyer": "the flyer's lattice (C in units of the target's d / c_L)",
        "interface": "the flyer-target interface",
    }[which]
    return c_max, where


#: the largest impact strain u_p / c_L a case may ask for: at 0.5 the elastic solution itself
#: puts a particle half a diameter into its neighbour, which the run's guard calls an
#: interpenetration (``run.validity``); past it a particle can pass its neighbour within a
#: step unseen (a flyer at 1e5 m/s, 9 c_L, ran "ok" with no damage)
MAX_IMPACT_STRAIN = 0.5


def impact_strain(case: dict, spr: Springs, flyer: Springs | None = None) -> float:
    """The compressive strain u_p / c_L of the impact's elastic solution in the target: a
    piston drives the face at its velocity, a flyer of the target's material at half its own,
    one of another material at v Z_f / (Z_f + Z_t) (acoustic impedances of the two lattices,
    which share d: mass x c_L per particle)."""
    drv = case["drive"]
    v = abs(float(drv["velocity"]))
    if drv["kind"] == "piston":
        u_p = v
    elif flyer is None:
        u_p = 0.5 * v
    else:
        z_f, z_t = flyer.mass * flyer.c_l, spr.mass * spr.c_l
        u_p = v * z_f / (z_f + z_t)
    return u_p / spr.c_l


def check_impact(case: dict, spr: Springs, flyer: Springs | None = None) -> None:
    """Refuse an impact the lattice cannot carry (:data:`MAX_IMPACT_STRAIN`), before it runs."""
    strain = impact_strain(case, spr, flyer)
    if strain >= MAX_IMPACT_STRAIN:
        v = float(case["drive"]["velocity"])
        raise CaseError(
            "drive.velocity",
            f"{v:g} m/s asks the lattice for an impact strain u_p / c_L of {strain:.2f} (c_L "
            f"{spr.c_l:.0f} m/s); at {MAX_IMPACT_STRAIN:g} or more a particle overlaps its "
            "neighbour by half a diameter in the elastic solution already, beyond what the "
            f"lattice can represent: keep drive.velocity below {v * MAX_IMPACT_STRAIN / strain:.0f}"
            " m/s (docs/model.md, 'What the lattice can carry')",
        )


def clock(
    case: dict,
    spr: Springs,
    rotation: bool,
    length: float,
    flyer_length: float,
    flyer: Springs | None = None,
) -> Clock:
    """The run's times; refuses an unstable time step.

    An explicit end time is reached exactly: dt is the requested C d / c_L or a little less,
    so that a whole number of steps lands on it. ``auto`` runs at least until the free-surface
    record is complete (flyer: arrival L / c_L, the plateau 2 L_f / c_L,f, and as long again
    for the release; piston: arrival and as long again), then until the end state has settled
    over a window of one elastic round trip 2 L / c_L (any reverberation that could break bonds
    again passes every depth twice in it), at most until max_end_time. ``flyer``: the springs of
    a flyer of another material, whose lattice and contact with the target bound dt too.
    """
    num = case["numerics"]
    check_impact(case, spr, flyer)
    c_max, where = time_step_limit(spr, rotation, num["damping_ratio"], flyer)
    c = num["time_step_factor"]
    if c > c_max:
        raise TimeStepError(
            "numerics.time_step_factor",
            f"{c:g} is above the stability limit {c_max:.4f} of {where} (velocity Verlet "
            f"needs a spectral radius <= 1; rotation {'on' if rotation else 'off'}, damping "
            f"ratio {num['damping_ratio']:g}). Use time_step_factor <= {c_max:.4f}.",
        )
    dt = c * spr.d / spr.c_l
    record = record_duration(length, flyer_length, spr.c_l, None if flyer is None else flyer.c_l)
    window = 2 * length / spr.c_l
    auto_end = num["end_time"] == AUTO
    if auto_end:
        end_time = record
        cap = num["max_end_time"]
        cap = record + 20 * length / spr.c_l if cap == AUTO else float(cap)
        if cap < end_time:
            raise CaseError(
                "numerics.max_end_time",
                f"{cap:g} s is shorter than the free-surface record needs ({end_time:.4g} s)",
            )
    else:
        end_time = float(num["end_time"])
        _check_steps("numerics.end_time", end_time, dt)
        dt = end_time / max(1, math.ceil(end_time / dt - 1e-9))
        cap = end_time
    _check_steps("numerics.max_end_time" if auto_end else "numerics.end_time", cap, dt)
    out_dt = case["outputs"]["output_interval"]
    sparse = out_dt == AUTO and auto_end
    if out_dt == AUTO:
        out_dt = auto_output_interval(record if auto_end else end_time, spr.d, spr.c_l)
        if out_dt == spr.d / spr.c_l:  # the floor in whole steps, none short of it by 2 % of
            out_dt = math.ceil(out_dt / dt - 0.02) * dt  # a step (the run rounds to steps)
    return Clock(
        dt=dt,
        max_time_step_factor=c_max,
        end_time=float(end_time),
        max_end_time=float(cap),
        settle_window=float(window),
        output_interval=float(max(out_dt, dt)),
        auto_end=auto_end,
        sparse_settling=sparse,
    )


# more time steps than this is no study (1e12 steps of the smallest scene are years of a core)
MAX_STEPS = 1e12


def _check_steps(key: str, end: float, dt: float) -> None:
    """Refuse an end time that no run reaches (its step count overflows every counter)."""
    steps = end / dt
    if not math.isfinite(steps) or steps > MAX_STEPS:
        raise CaseError(
            key,
            f"{end:g} s is {steps:.3g} time steps of {dt:.3g} s, more than {MAX_STEPS:.0e}; "
            "give an end time in seconds (a shock crosses a mm in about 100 ns)",
        )
