"""The time loop: one case from its initial state to its outputs (MODEL.md sections 7 and 8).

``Simulation`` holds the state (the bundles of ``kernels.state``, allocated by ``run.state``),
steps the compiled loop (``kernels.integrate.advance``) and reads the state out; its run
(``run.loop``) steps it between output samples, taken by ``recorder.Recorder``, and the end
state is read by ``diagnostics.end_state``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from lsmstudy.kernels.jit import LITERAL, call_literal  # LITERAL: also for callers of run
from lsmstudy.kernels.state import (
    ACC_CONTACT,
    GUARD_ERROR,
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
from lsmstudy.run.loop import GUARD_EVERY  # noqa: F401 (here too, for callers of run)
from lsmstudy.run.state import allocate
from lsmstudy.run.validity import check_validity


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
        arrays for the dataset (``run.loop.run_loop``, which says how)."""
        from lsmstudy.run.loop import run_loop

        return run_loop(self, progress, energy_tolerance, compiled_samples)

    def _sample(self, recorder, tolerance: float) -> None:
        err = recorder.sample(self)
        self.check_validity(err, tolerance, recorder.finite, recorder.min_separation)

    def check_validity(self, energy_error, tolerance, finite=None, min_separation=None) -> None:
        """Stop with a ModelValidityError where the numbers no longer mean anything
        (``run.validity``)."""
        check_validity(self, energy_error, tolerance, finite, min_separation)
