"""The time series of a run: one sample of every recorded quantity per output time.

The energy columns and the total come from the ledger (``kernels.state.LEDGER``); the error is
energy_error = |total - initial total - input| / max(initial total + input so far).

A small scene (up to ``COMPILED_UP_TO`` particles) takes its samples inside the compiled loop
(``Recorder.advance``, ``kernels.record``): the same numbers, to the bit, without the Python
work of a sample, which there costs as much as the steps between two samples.
"""

from __future__ import annotations

import numpy as np

from lsmstudy.kernels.jit import LITERAL, call_literal
from lsmstudy.kernels.sample import (
    S_BROKEN,
    S_FINITE,
    S_FREE_SURFACE,
    S_KINETIC,
    S_MIN_SEPARATION,
    S_STRAIN,
    SAMPLE_SIZE,
    take,
)
from lsmstudy.kernels.state import (
    ACC_CONTACT,
    GUARD_E0,
    LEDGER,
    N_STEPS,
    Probes,
    booked_values,
    ledger_error,
)
from lsmstudy.run.diagnostics import make_probes

ENERGY_TERMS = tuple(name for name, _, _ in LEDGER)
SERIES = ("free_surface_velocity", *ENERGY_TERMS, "energy_error", "damage_fraction")
# scenes of up to this many particles sample inside the compiled loop. A Python sample and the
# call into the loop before it cost about 30 us (measured on a 480-particle scene, where two
# steps take about 130 us); a scene of 26,670 particles takes 2 ms a step
COMPILED_UP_TO = 10_000


def energy_error(energies: dict, guard, first: bool) -> float:
    """The energy error of one sample of the ledger (``kernels.state.ledger_error``); the
    first sample of a run sets the initial total guard[GUARD_E0]."""
    total = 0.0
    work = 0.0
    for name, kind, _ in LEDGER:
        if kind == "input":
            work += energies[name]
        else:
            total += energies[name]
    if first:
        guard[GUARD_E0] = total
    return ledger_error(total, work, guard)


def _csr(lists, dtype) -> tuple[np.ndarray, np.ndarray]:
    start = np.zeros(len(lists) + 1, np.int64)
    start[1:] = np.cumsum([len(v) for v in lists])
    flat = np.concatenate([np.asarray(v, dtype) for v in lists]) if lists else np.zeros(0, dtype)
    return flat.astype(dtype), start


def _whole_rows(sim, members) -> tuple[np.ndarray, np.ndarray]:
    """Each probe's lattice rows (CSR) where its particles are the target's sites of whole rows,
    so that its bonds' virial is the rows' (``Books.row_virial``); else empty (the slots' path).

    A slot's weight is 1/2 per end in the slab; a row's virial holds half of each slot with an
    end in it: the two agree when the slab is whole rows."""
    lat = sim.scene.lattice
    is_target = sim.scene.is_target
    rows = []
    for m in members:
        r = np.unique(np.asarray(m) // lat.n_cols)
        whole = np.flatnonzero(is_target.reshape(lat.n_rows, lat.n_cols)[r].ravel())
        sites = (r[:, None] * lat.n_cols + np.arange(lat.n_cols)).ravel()[whole]
        if not np.array_equal(np.sort(np.asarray(m)), sites):
            return np.zeros(0, np.int64), np.zeros(1, np.int64)
        rows.append(r)
    return _csr(rows, np.int64)


class Recorder:
    """Collects samples of a Simulation; ``arrays()`` gives the dataset's time series.

    A sample is one compiled call (``kernels.sample.take``): energies, damage, the free surface,
    the probes and the numbers the validity checks need, in passes over the lattice that run on
    every thread and give the same bits on any number of them.
    """

    def __init__(self, sim):
        scene = sim.scene
        self.probes = make_probes(scene, scene.n_probes) if scene.n_probes > 0 else None
        n = scene.lattice.n_particles
        # the probes as the compiled sample reads them (kernels.state.Probes)
        if self.probes is not None:
            p = self.probes
            members, member_start = _csr(p.members, np.int64)
            slots, slot_start = _csr(p.bonds, np.int64)
            rows, row_start = _whole_rows(sim, p.members)
            self.probe_arrays = Probes(
                members=members,
                member_start=member_start,
                slots=slots,
                weights=np.concatenate(p.weights) if p.weights else np.zeros(0),
                slot_start=slot_start,
                rows=rows,
                row_start=row_start,
                slab=p.slab.astype(np.int64),
                per_member=1.0 / (p.area * np.maximum(np.diff(member_start), 1)),
            )
        else:
            empty, start = np.zeros(0, np.int64), np.zeros(1, np.int64)
            self.probe_arrays = Probes(
                members=empty,
                member_start=start,
                slots=empty,
                weights=np.zeros(0),
                slot_start=start,
                rows=empty,
                row_start=start,
                slab=np.full(n, -1, np.int64),
                per_member=np.zeros(0),
            )
        self._n_probes = self.probe_arrays.member_start.size - 1
        self._target = np.ascontiguousarray(sim.target_bond)
        self._n_target = sim.n_target_bonds0
        self._out = np.zeros(SAMPLE_SIZE + 2 * self._n_probes)
        #: whether this run's samples are taken inside the compiled loop (``advance``)
        self.compiled = n <= COMPILED_UP_TO
        self.time: list[float] = []
        self.columns: dict[str, list[float]] = {k: [] for k in SERIES}
        self.probe_velocity: list[np.ndarray] = []
        self.probe_stress: list[np.ndarray] = []
        #: the last sample's validity numbers: all positions and velocities finite, and the
        #: smallest centre distance over intact bonds and contact pairs (m)
        self.finite = True
        self.min_separation = float("inf")

    def sample(self, sim) -> float:
        """Record the present state; returns its energy error.

        The initial total and the error's running scale live in the simulation's guard array,
        which the checks inside the compiled loop update too: one state for both."""
        sc = sim.scene
        out = self._out
        call_literal(
            take,
            LITERAL,
            sim._calls,
            particles=sim.particles,
            slots=sim.slots,
            pairs=sim.contacts,
            consts=sim.constants,
            books=sim.books,
            rotation=sc.rotation,
            contacts=sc.contacts,
            target=self._target,
            rear_idx=sim.boundary.rear_idx,
            probes=self.probe_arrays,
            out=out,
            damping=sim.damping,
        )
        acc = sim.books.acc
        en = {
            "kinetic_energy": float(out[S_KINETIC]),
            "strain_energy": float(out[S_STRAIN] + acc[ACC_CONTACT]),
        }
        en.update(booked_values(acc))
        err = energy_error(en, sim.guard, first=not self.time)
        cols = self.columns
        self.time.append(sim.time)
        cols["free_surface_velocity"].append(float(out[S_FREE_SURFACE]))
        for key, value in en.items():
            cols[key].append(value)
        cols["energy_error"].append(err)
        cols["damage_fraction"].append(
            float(out[S_BROKEN]) / self._n_target if self._n_target else 0.0
        )
        if self.probes is not None:
            m = self._n_probes
            self.probe_velocity.append(out[SAMPLE_SIZE : SAMPLE_SIZE + m].copy())
            self.probe_stress.append(
                -out[SAMPLE_SIZE + m : SAMPLE_SIZE + 2 * m] * self.probe_arrays.per_member
            )
        self.finite = bool(out[S_FINITE] == 1.0)
        self.min_separation = float(out[S_MIN_SEPARATION])
        return err

    def advance(self, sim, stop: int, per_sample: int, n_max: int, tolerance: float) -> None:
        """Run ``sim`` to step ``stop``, taking the sample of every step on the way that is a
        multiple of ``per_sample`` or is ``n_max`` (the last), as ``Simulation.advance`` and
        ``sample`` between them would: the same measured force passes, numbers and checks
        (a failed check raises ``ModelValidityError`` at its sample). The run's first sample
        is ``sample``'s."""
        from lsmstudy.kernels.record import INVALID, REACHED, advance_recording, log_width

        sc = sim.scene
        m = self._n_probes
        log = np.empty(((stop - sim.step) // per_sample + 2, log_width(m)))
        n_log = 0
        limit = 0.5 * sc.springs.d  # Simulation.check_validity's
        while True:
            code, n_log = call_literal(
                advance_recording,
                LITERAL,
                sim._calls,
                stop=stop,
                per_sample=per_sample,
                n_max=n_max,
                tolerance=tolerance,
                min_separation=limit,
                particles=sim.particles,
                slots=sim.slots,
                pairs=sim.contacts,
                consts=sim.constants,
                boundary=sim.boundary,
                books=sim.books,
                guard=sim.guard,
                guard_every=sim.guard_every,
                rotation=sc.rotation,
                fracture=sc.fracture,
                contacts=sc.contacts,
                target=self._target,
                n_target=self._n_target,
                probes=self.probe_arrays,
                out=self._out,
                log=log,
                n_log=n_log,
                damping=sim.damping,
            )
            sim.step = int(sim.contacts.counts[N_STEPS])
            sim.time = sim.step * sc.dt
            if code != REACHED and code != INVALID:
                sim.serve_loop()  # grow the pair buffers (or stop on the energy guard)
                continue
            self._extend(log[:n_log])
            if code == INVALID:
                sim.check_validity(self.columns["energy_error"][-1], tolerance, self.finite,
                                   self.min_separation)  # fmt: skip
                raise AssertionError("a compiled sample failed a check that passes in Python")
            return

    def _extend(self, log: np.ndarray) -> None:
        """Append the rows of ``kernels.record``'s log."""
        from lsmstudy.kernels import record as r

        if not log.shape[0]:
            return
        self.time.extend(log[:, r.L_TIME].tolist())
        cols = self.columns
        cols["free_surface_velocity"].extend(log[:, r.L_FREE_SURFACE].tolist())
        for q, key in enumerate(ENERGY_TERMS):
            cols[key].extend(log[:, r.L_LEDGER + q].tolist())
        cols["energy_error"].extend(log[:, r.L_ERROR].tolist())
        cols["damage_fraction"].extend(log[:, r.L_DAMAGE].tolist())
        if self.probes is not None:
            m = self._n_probes
            self.probe_velocity.extend(log[:, r.L_PROBES : r.L_PROBES + m].copy())
            self.probe_stress.extend(log[:, r.L_PROBES + m : r.L_PROBES + 2 * m].copy())
        self.finite = bool(log[-1, r.L_FINITE] == 1.0)
        self.min_separation = float(log[-1, r.L_MIN_SEPARATION])

    def arrays(self) -> tuple[dict, dict]:
        """(data, coords) of the time series."""
        data = {k: np.array(v) for k, v in self.columns.items()}
        coords = {"time": np.array(self.time)}
        if self.probes is not None:
            data["probe_velocity"] = np.array(self.probe_velocity).T
            data["probe_stress"] = np.array(self.probe_stress).T
            coords["probe"] = self.probes.depth
        return data, coords
