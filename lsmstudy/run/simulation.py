"""The time loop: one case from its initial state to its outputs (MODEL.md sections 7 and 8).

``Simulation`` holds the state (the bundles of ``kernels.state``, allocated by ``run.state``)
and runs the compiled loop
(``kernels.integrate.advance``) between output samples; the samples are taken by
``recorder.Recorder`` and the end state is read by ``diagnostics.end_state``.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from typing import Any

import numba
import numpy as np

from lsmstudy.kernels.jit import LITERAL, call_literal  # LITERAL: also for callers of run
from lsmstudy.kernels.state import (
    ACC_CONTACT,
    GUARD_ERROR,
    GUARD_MAX,
    GUARD_STOP,
    GUARD_TOLERANCE,
    N_GUARD,
    N_PAIRS,
    N_REBUILDS,
    N_STEPS,
    NEEDED,
    REBUILD,
    ROOM,
    booked_values,
)
from lsmstudy.model.scene import Scene
from lsmstudy.run.settling import damage_rate, settled
from lsmstudy.run.state import allocate
from lsmstudy.run.threads import Governor, compile_time, numba_threads
from lsmstudy.run.validity import check_validity

# steps between the energy checks inside the compiled loop. An energy pass costs about three
# steps (every bond's exact geometry): every 256 steps it costs about 1 % of a run
# (benchmarks/kernel.py); the samples (every output interval) are checked as well
GUARD_EVERY = 256


def _kernels():
    from lsmstudy.kernels import bonds, contacts, integrate

    return bonds, contacts, integrate


def _grown(a: np.ndarray, size: int) -> np.ndarray:
    out = np.zeros(size, a.dtype)
    out[: a.shape[0]] = a
    return out


class Simulation:
    """The state of one running case and its time loop.

    ``particles``, ``slots``, ``contacts``, ``constants``, ``boundary`` and ``books`` are the
    bundles the kernels take (``kernels.state``); ``x``, ``vx``, ... name their arrays.
    """

    def __init__(self, scene: Scene, threads: int | None = None):
        self.scene = scene
        self.threads = threads
        bundles = allocate(scene)
        self.particles = bundles.particles
        self.slots = bundles.slots
        self.contacts = bundles.contacts
        self.constants = bundles.constants
        self.boundary = bundles.boundary
        self.books = bundles.books
        z = np.zeros
        lat = scene.lattice
        state = self.slots.state
        # the energy guard inside the loop: off until a run has taken its first sample
        self.guard = z(N_GUARD)
        self.guard_every = 0
        self.time = 0.0
        self.step = 0
        self.target_bond = (state == 1) & scene.is_target[lat.bond_i] & scene.is_target[lat.bond_j]
        self.n_target_bonds0 = int(np.count_nonzero(self.target_bond))
        self.n_bonds0 = int(np.count_nonzero(state == 1))
        self._calls: dict = {}  # the kernels' entry points by their arguments (call_literal)

    # the arrays by their names (kernels.state.Particles)
    x = property(lambda self: self.particles.x)
    y = property(lambda self: self.particles.y)
    theta = property(lambda self: self.particles.theta)
    vx = property(lambda self: self.particles.vx)
    vy = property(lambda self: self.particles.vy)
    omega = property(lambda self: self.particles.omega)
    fx = property(lambda self: self.particles.fx)
    fy = property(lambda self: self.particles.fy)
    tau = property(lambda self: self.particles.tau)
    state = property(lambda self: self.slots.state)
    acc = property(lambda self: self.books.acc)
    counts = property(lambda self: self.contacts.counts)

    @property
    def damping(self) -> bool:
        """The bond dashpots are on (the damped bond pass: ``kernels.bonds.bond_pass_for``)."""
        return bool(self.constants.gamma > 0.0)

    @property
    def n_pairs(self) -> int:
        return int(self.contacts.counts[N_PAIRS])

    @property
    def n_rebuilds(self) -> int:
        return int(self.contacts.counts[N_REBUILDS])

    def _grow_pairs(self) -> None:
        """Give the pair buffers the room the loop asked for (counts[NEEDED]), and some, and the
        rebuild's scratch what it asked for (counts[ROOM])."""
        c = self.contacts
        if c.counts[NEEDED] > 0:
            size = 2 * int(c.counts[NEEDED]) + 64
            c = c._replace(
                pair_i=_grown(c.pair_i, size),
                pair_j=_grown(c.pair_j, size),
                pair_ft=_grown(c.pair_ft, size),
            )
        if c.counts[ROOM] > 0:
            size = int(1.25 * c.counts[ROOM]) + 64
            c = c._replace(room_i=np.empty(size, np.int64), room_j=np.empty(size, np.int64))
        self.contacts = c
        c.counts[NEEDED] = 0
        c.counts[ROOM] = 0

    def recompute_forces(self) -> None:
        """Forces of the present state (the start of a run, or after editing the state)."""
        _, _, integ = _kernels()
        sc = self.scene
        if sc.contacts:
            self.contacts.counts[REBUILD] = 1
            while not integ.rebuild_pairs(
                self.contacts, self.particles, self.slots, self.constants
            ):
                self._grow_pairs()
        call_literal(
            integ.recompute_forces,
            LITERAL,
            self._calls,
            particles=self.particles,
            slots=self.slots,
            pairs=self.contacts,
            consts=self.constants,
            boundary=self.boundary,
            books=self.books,
            rotation=sc.rotation,
            contacts=sc.contacts,
            damping=self.damping,
        )

    def advance(self, n_steps: int, measure: bool = False) -> None:
        """n_steps steps of the compiled loop, growing the pair buffers when it asks.

        ``measure``: the last step's force pass also measures what an output sample reads
        (``Books.chunk_sums``, ``row_virial``), which then costs almost nothing. Code that edits
        the state between steps must call ``recompute_forces`` (which measures anew) before a
        sample, or the sample reads the measurement of the unedited state."""
        _, _, integ = _kernels()
        sc = self.scene
        done = 0
        while done < n_steps:
            done += call_literal(
                integ.advance,
                LITERAL,
                self._calls,
                n_steps=n_steps - done,
                particles=self.particles,
                slots=self.slots,
                pairs=self.contacts,
                consts=self.constants,
                boundary=self.boundary,
                books=self.books,
                guard=self.guard,
                guard_every=self.guard_every,
                rotation=sc.rotation,
                fracture=sc.fracture,
                contacts=sc.contacts,
                measure=measure,
                damping=self.damping,
            )
            self.serve_loop()
        self.step += n_steps
        self.time = self.step * sc.dt

    def serve_loop(self) -> None:
        """What the compiled loop asked for when it returned early: room in the pair buffers
        (grown here), or a stop on the energy guard (raised here as ModelValidityError)."""
        if self.contacts.counts[NEEDED] > 0 or self.contacts.counts[ROOM] > 0:
            self._grow_pairs()
        if self.contacts.counts[GUARD_STOP]:
            self.step = int(self.contacts.counts[N_STEPS])
            self.time = self.step * self.scene.dt
            self.check_validity(float(self.guard[GUARD_ERROR]), self.guard[GUARD_TOLERANCE])
            raise AssertionError("the energy guard stopped the loop without cause")

    # -- what the state holds ---------------------------------------------------------------
    def kinetic_energy(self) -> float:
        _, _, integ = _kernels()
        return float(integ.kinetic_energy(self.particles, self.constants, self.scene.rotation))

    def strain_energy(self) -> float:
        """Bonds and contacts (the contact part as of the last force evaluation)."""
        bonds, _, _ = _kernels()
        u = bonds.bond_energy(self.slots, self.particles, self.constants, self.scene.rotation)
        return float(u + self.books.acc[ACC_CONTACT])

    def energies(self) -> dict[str, float]:
        """The ledger's terms (``kernels.state.LEDGER``) now, computed afresh by serial passes.

        Public reference read-out: the loop's samples take the same terms from its compiled
        sample (``kernels.sample``); tests and benchmarks compare the two.
        """
        out = {"kinetic_energy": self.kinetic_energy(), "strain_energy": self.strain_energy()}
        out.update(booked_values(self.books.acc))
        return out

    def probe_stress(self, probes) -> np.ndarray:
        """Mean virial sigma_xx per probe slab now (Pa), by the exact slot-by-slot path.

        Public reference read-out, like :meth:`energies`: the samples' row-virial path must
        equal it (tests/test_parallel.py, tests/test_snapshots.py).
        """
        bonds, contacts, _ = _kernels()
        sc = self.scene
        out = np.zeros(probes.depth.size)
        for q in range(probes.depth.size):
            out[q] = bonds.bond_virial_xx(
                probes.bonds[q],
                probes.weights[q],
                self.slots,
                self.particles,
                self.constants,
                sc.rotation,
            )
        if sc.contacts and self.n_pairs > 0:
            out += contacts.contact_virial_xx(
                self.contacts, self.particles, self.constants, probes.slab, probes.depth.size
            )
        n_members = np.array([m.size for m in probes.members])
        return -out / (probes.area * n_members)

    def damage_fraction(self) -> float:
        if self.n_target_bonds0 == 0:
            return 0.0
        broken = np.count_nonzero((self.state != 1) & self.target_bond)
        return broken / self.n_target_bonds0

    def min_separation(self) -> float:
        """Smallest centre distance over intact bonds and contact pairs (m)."""
        _, contacts, _ = _kernels()
        return float(
            contacts.min_separation(
                self.slots, self.contacts, self.particles, self.constants.y_period
            )
        )

    # -- the run ----------------------------------------------------------------------------
    def run(
        self,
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
        from lsmstudy.run.diagnostics import VoidRims, assess, end_state, pullback, spall_plane
        from lsmstudy.run.failure import failure_modes
        from lsmstudy.run.recorder import Recorder
        from lsmstudy.run.snapshots import Snapshots

        sc = self.scene
        t_start = _time.perf_counter()
        tolerance = sc.energy_tolerance if energy_tolerance is None else energy_tolerance
        self.guard[GUARD_TOLERANCE] = tolerance
        recorder = Recorder(self)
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
        rims = VoidRims(self) if has_voids else None
        snapshots = Snapshots(sc)  # outputs.snapshots: the loop also stops on their steps
        checks: list[tuple[int, Any]] = []
        loop_time = 0.0
        end_reason = "end_time"
        with numba_threads(self.threads):
            governor = Governor(numba.get_num_threads())
            self.recompute_forces()
            self._sample(recorder, tolerance)  # sets the guard's initial total and scale
            self.guard_every = GUARD_EVERY
            checks.append((0, assess(self, rims)))
            while self.step < n_max:
                target = min(
                    (self.step // per_check + 1) * per_check,
                    n_max,
                    snapshots.next_step(self.step) or n_max,
                )
                if sparse and self.step < n_min < target:
                    target = n_min  # the record's end: its last sample
                target = governor.plan(self.step, target)
                if governor.active:
                    numba.set_num_threads(governor.count())
                # after the record of a sparse run: samples at the checks only
                stride = per_check if sparse and self.step >= n_min else per_sample
                step0 = self.step
                t0 = _time.perf_counter()
                if compiled:  # the samples up to target (and at it) taken on the way
                    # (the record's end sampled as a last step is: with its measured pass)
                    at_end = sparse and target == n_min
                    recorder.advance(self, target, stride, n_min if at_end else n_max, tolerance)
                else:
                    target = min(target, (self.step // stride + 1) * stride)
                    ends = target % stride == 0 or target == n_max
                    self.advance(target - self.step, ends or (sparse and target == n_min))
                seconds = _time.perf_counter() - t0
                loop_time += seconds
                governor.record(step0, self.step, seconds)
                last = self.step == n_max
                if snapshots.due(self.step):
                    snapshots.take(self)
                sampled = self.step % stride == 0 or last or (sparse and self.step == n_min)
                if sampled and not compiled:
                    self._sample(recorder, tolerance)
                if self.step % per_check == 0 or last:
                    checks.append((self.step, assess(self, rims)))
                    if (
                        sc.auto_end
                        and self.step >= n_min
                        and settled(checks, window, sc.settle_tolerance)
                    ):
                        end_reason = "settled"
                        if not sampled:
                            self._sample(recorder, tolerance)
                        break
                    del checks[: max(0, len(checks) - 8)]
                if progress is not None:
                    progress(self.step / n_max)
            else:
                end_reason = "max_end_time" if sc.auto_end else "end_time"
        final = checks[-1][1]
        is_settled = settled(checks, window, sc.settle_tolerance)
        rate = damage_rate(checks, window, dt)
        data, coords = recorder.arrays()
        end_state(self, final, data, coords)
        failure_modes(self, final, data, coords)
        snap_data, snap_coords = snapshots.arrays()
        data.update(snap_data)
        coords.update(snap_coords)
        du, sigma, spall_note = pullback(
            coords["time"],
            data["free_surface_velocity"],
            sc.material.density * sc.springs.c_l,
            2 * sc.flyer_length / sc.flyer_springs.c_l,
            spall_plane(final),
            n_min * dt if sparse else math.inf,
        )
        wall = _time.perf_counter() - t_start
        n_present = int(np.count_nonzero(sc.present))
        data.update(
            {
                "wall_time": wall,
                "loop_time": loop_time,
                "compile_time": compile_time(),
                "n_particles": n_present,
                "n_bonds": self.n_bonds0,
                "n_steps": self.step,
                "particle_steps_per_second": n_present * self.step / max(loop_time, 1e-12),
                "time_step": dt,
                "max_time_step_factor": sc.max_time_step_factor,
                "sample_length": sc.length,
                "flyer_thickness": sc.flyer_length,
                "longitudinal_wave_speed": sc.springs.c_l,
                "shear_wave_speed": sc.springs.c_s,
                "n_contact_rebuilds": self.n_rebuilds,
                "pullback_velocity": du,
                "spall_strength": sigma,
                # the samples' and the checks inside the loop's
                "max_energy_error": max(float(np.max(data["energy_error"])), self.guard[GUARD_MAX]),
                "settled": np.int8(is_settled),
                "final_damage_rate": rate,
            }
        )
        notes = {
            "end_reason": end_reason,
            "spall": spall_note,
            "end_time": self.time,
            "threads": governor.mean_threads(),
        }
        return {"data": data, "coords": coords, "notes": notes}

    def _sample(self, recorder, tolerance: float) -> None:
        err = recorder.sample(self)
        self.check_validity(err, tolerance, recorder.finite, recorder.min_separation)

    def check_validity(self, energy_error, tolerance, finite=None, min_separation=None) -> None:
        """Stop with a ModelValidityError where the numbers no longer mean anything
        (``run.validity``)."""
        check_validity(self, energy_error, tolerance, finite, min_separation)
