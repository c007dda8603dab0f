"""One case from a mapping to its outputs: resolve, build, compile once, run, and the Dataset.

``simulate(case)`` returns an xarray Dataset; ``run_case(case)`` the same outputs as plain
numpy (what a study's workers send back); ``warm_up()`` compiles every kernel of a variant
(rotation, damping) (or loads it from the on-disk cache) on a tiny scene, once per process.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Mapping
from typing import Any

from lsmstudy import __version__
from lsmstudy.model.case import resolve_case
from lsmstudy.model.scene import build_scene, case_strip
from lsmstudy.model.strip import strip_case
from lsmstudy.run.strip import check_strip, expand
from lsmstudy.run.threads import _COMPILE_TIME

#: the tiny case that compiles every kernel of its variant (rotation, damping, probes and a
#: flyer on), and that a worker runs first to pay its one-time costs (converge's measured task)
WARM_UP_CASE = {
    "sample": {"length": 60e-6, "width": 40e-6, "particle_diameter": 10e-6},
    "drive": {"kind": "flyer", "thickness": 20e-6, "velocity": 10.0},
    "numerics": {"end_time": 2e-9, "damping_ratio": 0.1, "rotation": True},
    "outputs": {"n_probes": 1},
}

#: the variants the kernels are compiled for, (rotation, damping) (``kernels.jit.call_literal``)
ALL_VARIANTS = ((True, True), (True, False), (False, True), (False, False))
#: what a case with the defaults runs: rotation (fracture) and the bond dashpots
DEFAULT_VARIANT = (True, True)

_WARM: set[tuple[bool, bool]] = set()


def variant(case: Mapping[str, Any]) -> tuple[bool, bool]:
    """(rotation, damping) of a resolved case: the bond pass and the kernels its run compiles
    (``kernels.bonds.bond_pass_for``); the scene's ``rotation`` and ``constants.gamma > 0``."""
    from lsmstudy.model.scene import switches

    return bool(switches(dict(case))[0]), bool(case["numerics"]["damping_ratio"] > 0.0)


def warm_up_case(rotation: bool, damping: bool) -> dict:
    """WARM_UP_CASE for one variant: without rotation the scene is y-uniform and does not
    fracture (auto would turn rotation off there, and an explicit false is refused elsewhere)."""
    num = {**WARM_UP_CASE["numerics"], "rotation": rotation}
    if not damping:
        num["damping_ratio"] = 0.0
    case = {**WARM_UP_CASE, "numerics": num}
    if not rotation:
        case["fracture"] = {"criterion": "none"}
    return case


def warm_up(which=(DEFAULT_VARIANT,)) -> float:
    """Compile (or load from the numba cache) every kernel of these variants ((rotation,
    damping) pairs; ``ALL_VARIANTS`` for all) on a tiny scene, once per process and variant;
    returns the seconds this call took (0 where all were done). ``run.threads.compile_time``
    keeps the process's sum, the same for every case of a variant compiled before."""
    from lsmstudy.kernels.warm import is_warm, mark_warm
    from lsmstudy.run.cache_check import check_new_folder
    from lsmstudy.run.simulation import Simulation

    t0 = _time.perf_counter()
    new = [(bool(r), bool(d)) for r, d in which if (bool(r), bool(d)) not in _WARM]
    if not new:  # the process's compile_time stays what it was
        return 0.0
    # the variants this warm-up compiles into the cache (no marker yet): checked after it
    filled = [key for key in new if not is_warm((key,))]
    for key in new:
        scene = build_scene(resolve_case(warm_up_case(*key)))
        Simulation(scene).run(compiled_samples=False)  # the samples of a large scene, in Python
        sim = Simulation(scene)
        sim.run(compiled_samples=True)  # and a small scene's, inside the compiled loop
        _WARM.add(key)
        mark_warm(key)
    if filled:
        check_new_folder(filled)
    dt = _time.perf_counter() - t0
    if _COMPILE_TIME:
        _COMPILE_TIME[0] += dt
    else:
        _COMPILE_TIME.append(dt)
    return dt


def run_case(
    case: Mapping[str, Any],
    threads: int | None = None,
    progress: Callable[[float], None] | None = None,
) -> dict[str, Any]:
    """Run one case; returns its outputs as plain numpy: {"data", "coords", "case", "attrs"}.

    ``simulate`` makes the Dataset of it; a study's workers return it as it is (no xarray to
    import in each worker process, and a cheaper trip back to the client).
    """
    t0 = _time.perf_counter()
    resolved = resolve_case(case)
    strip = case_strip(resolved)
    scene = build_scene(resolved if strip is None else strip_case(resolved, strip))
    warm_up((variant(resolved),))
    from lsmstudy.run.simulation import Simulation

    sim = Simulation(scene, threads=threads)
    out = sim.run(progress=progress)
    strip_used = {"numerics.strip": "false"}
    if strip is not None:
        why = check_strip(sim, strip)
        if why is None:
            expand(out, strip, resolved, sim)
            strip_used = strip.used()
        else:  # the strip cannot stand for the full width: the run at the full width
            scene = build_scene(resolved)
            out = Simulation(scene, threads=threads).run(progress=progress)
            strip_used = {"numerics.strip": "false", "numerics.strip_note": why}
    out["data"]["wall_time"] = _time.perf_counter() - t0
    out["case"] = resolved
    notes = out.pop("notes")
    used = scene.used()
    used["numerics.end_time"] = notes["end_time"]
    used.update(strip_used)
    out["attrs"] = {
        "lsmstudy_version": __version__,
        "rotation": "true" if scene.rotation else "false",
        "contacts": "true" if scene.contacts else "false",
        "time_step_factor": scene.time_step_factor,
        "end_time": notes["end_time"],
        "end_reason": notes["end_reason"],
        "spall": notes["spall"],
        "output_interval": scene.output_interval,
        "threads": notes["threads"],  # the steps' mean numba threads (run.threads.Governor)
        "status": "ok",
        **{f"used.{key}": value for key, value in used.items()},
    }
    return out


def simulate(
    case: Mapping[str, Any],
    threads: int | None = None,
    progress: Callable[[float], None] | None = None,
):
    """Run one case and return its xarray Dataset (see README for the case's keys)."""
    from lsmstudy.run.dataset import make_dataset

    out = run_case(case, threads=threads, progress=progress)
    return make_dataset(out["data"], out["coords"], out["case"], out["attrs"])
