"""A Simulation's run (``Simulation.run``): the time loop from the initial state to the end,
samples, snapshots and end-state checks on the way, then the arrays of the dataset.

``run_loop`` steps the compiled loop between samples and end-state checks and decides when the
run has ended; ``_outputs`` assembles what a case reports from the recorder, the snapshots, the
last check and the run's counters.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from typing import Any

import numba
import numpy as np

from lsmstudy.kernels.state import GUARD_MAX, GUARD_TOLERANCE
from lsmstudy.run.diagnostics import VoidRims, assess, end_state, pullback, spall_plane
from lsmstudy.run.failure import failure_modes
from lsmstudy.run.recorder import Recorder
from lsmstudy.run.settling import damage_rate, settled
from lsmstudy.run.snapshots import Snapshots
from lsmstudy.run.threads import Governor, compile_time, numba_threads

# steps between the energy checks inside the compiled loop. An energy pass costs about three
# steps (every bond's exact geometry): every 256 steps it costs about 1 % of a run
# (benchmarks/kernel.py); the samples (every output interval) are checked as well
GUARD_EVERY = 256


def run_loop(
    sim,
    progress: Callable[[float], None] | None = None,
    energy_tolerance: float | None = None,
    compiled_samples: bool | None = None,
) -> dict[str, Any]:
    """Run to the scene's end (its end time, or until its end state settles); returns the
    arrays for the dataset.

    Outputs are sampled every output interval and at the end; with the auto interval and an
    auto end (``Scene.sparse_settling``), every output interval to the end of the
    free-surface record (and at it), then only at the end-state checks. The end-state
    diagnostics are assessed every quarter of the settling window; the end state has
    settled when it is the same (``EndState.same_as``) as one window before. An auto end
    stops at the first such check after the free-surface record is complete, or at the cap.

    ``compiled_samples``: take the samples inside the compiled loop (``Recorder.advance``;
    the same numbers); None: where the scene is small (``recorder.COMPILED_UP_TO``).
    """
    sc = sim.scene
    t_start = _time.perf_counter()
    tolerance = sc.energy_tolerance if energy_tolerance is None else energy_tolerance
    sim.guard[GUARD_TOLERANCE] = tolerance
    recorder = Recorder(sim)
    compiled = recorder.compiled if compiled_samples is None else compiled_samples
    dt = sc.dt
    per_sample = max(1, round(sc.output_interval / dt))
    n_min = math.ceil(sc.end_time / dt - 1e-9)
    n_max = math.ceil(sc.max_end_time / dt - 1e-9) if sc.auto_end else n_min
    per_check = max(1, round(sc.settle_window / 4 / dt))
    window = 4 * per_check
    # the auto interval with an auto end: once the free-surface record is complete, the
    # run only settles, and a sample at each end-state check shows it (issue 22)
    sparse = sc.sparse_settling and sc.auto_end
    micro = sc.microstructure
    has_voids = micro is not None and micro.voids is not None and micro.voids.n_voids > 0
    rims = VoidRims(sim) if has_voids else None
    snapshots = Snapshots(sc)  # outputs.snapshots: the loop also stops on their steps
    checks: list[tuple[int, Any]] = []
    loop_time = 0.0
    end_reason = "end_time"
    with numba_threads(sim.threads):
        governor = Governor(numba.get_num_threads())
        sim.recompute_forces()
        sim._sample(recorder, tolerance)  # sets the guard's initial total and scale
        sim.guard_every = GUARD_EVERY
        checks.append((0, assess(sim, rims)))
        while sim.step < n_max:
            target = min(
                (sim.step // per_check + 1) * per_check,
                n_max,
                snapshots.next_step(sim.step) or n_max,
            )
            if sparse and sim.step < n_min < target:
                target = n_min  # the record's end: its last sample
            target = governor.plan(sim.step, target)
            if governor.active:
                numba.set_num_threads(governor.count())
            # after the record of a sparse run: samples at the checks only
            stride = per_check if sparse and sim.step >= n_min else per_sample
            step0 = sim.step
            t0 = _time.perf_counter()
            if compiled:  # the samples up to target (and at it) taken on the way
                # (the record's end sampled as a last step is: with its measured pass)
                at_end = sparse and target == n_min
                recorder.advance(sim, target, stride, n_min if at_end else n_max, tolerance)
            else:
                target = min(target, (sim.step // stride + 1) * stride)
                ends = target % stride == 0 or target == n_max
                sim.advance(target - sim.step, ends or (sparse and target == n_min))
            seconds = _time.perf_counter() - t0
            loop_time += seconds
            governor.record(step0, sim.step, seconds)
            last = sim.step == n_max
            if snapshots.due(sim.step):
                snapshots.take(sim)
            sampled = sim.step % stride == 0 or last or (sparse and sim.step == n_min)
            if sampled and not compiled:
                sim._sample(recorder, tolerance)
            if sim.step % per_check == 0 or last:
                checks.append((sim.step, assess(sim, rims)))
                if (
                    sc.auto_end
                    and sim.step >= n_min
                    and settled(checks, window, sc.settle_tolerance)
                ):
                    end_reason = "settled"
                    if not sampled:
                        sim._sample(recorder, tolerance)
                    break
                del checks[: max(0, len(checks) - 8)]
            if progress is not None:
                progress(sim.step / n_max)
        else:
            end_reason = "max_end_time" if sc.auto_end else "end_time"
    return _outputs(
        sim, recorder, snapshots, checks, window, n_min if sparse else None, loop_time, t_start,
        end_reason, governor,
    )  # fmt: skip


def _outputs(
    sim, recorder, snapshots, checks, window, sparse_from, loop_time, t_start, end_reason, governor
) -> dict[str, Any]:
    """The arrays of the dataset after the loop: the recorder's samples, the end state and the
    failure modes of the last check, the snapshots, the pullback (read only inside the densely
    sampled record: before ``sparse_from``, a step, where the run sampled sparsely after it)
    and the run's counters."""
    sc, dt = sim.scene, sim.scene.dt
    final = checks[-1][1]
    is_settled = settled(checks, window, sc.settle_tolerance)
    rate = damage_rate(checks, window, dt)
    data, coords = recorder.arrays()
    end_state(sim, final, data, coords)
    failure_modes(sim, final, data, coords)
    snap_data, snap_coords = snapshots.arrays()
    data.update(snap_data)
    coords.update(snap_coords)
    du, sigma, spall_note = pullback(
        coords["time"],
        data["free_surface_velocity"],
        sc.material.density * sc.springs.c_l,
        2 * sc.flyer_length / sc.flyer_springs.c_l,
        spall_plane(final),
        math.inf if sparse_from is None else sparse_from * dt,
    )
    wall = _time.perf_counter() - t_start
    n_present = int(np.count_nonzero(sc.present))
    data.update(
        {
            "wall_time": wall,
            "loop_time": loop_time,
            "compile_time": compile_time(),
            "n_particles": n_present,
            "n_bonds": sim.n_bonds0,
            "n_steps": sim.step,
            "particle_steps_per_second": n_present * sim.step / max(loop_time, 1e-12),
            "time_step": dt,
            "max_time_step_factor": sc.max_time_step_factor,
            "sample_length": sc.length,
            "flyer_thickness": sc.flyer_length,
            "longitudinal_wave_speed": sc.springs.c_l,
            "shear_wave_speed": sc.springs.c_s,
            "n_contact_rebuilds": sim.n_rebuilds,
            "pullback_velocity": du,
            "spall_strength": sigma,
            # the samples' and the checks inside the loop's
            "max_energy_error": max(float(np.max(data["energy_error"])), sim.guard[GUARD_MAX]),
            "settled": np.int8(is_settled),
            "final_damage_rate": rate,
        }
    )
    notes = {
        "end_reason": end_reason,
        "spall": spall_note,
        "end_time": sim.time,
        "threads": governor.mean_threads(),
    }
    return {"data": data, "coords": coords, "notes": notes}
