"""The time series of a run: one sample of every recorded quantity per output time.

The energy columns and the total come from the ledger (``kernels.state.LEDGER``); the error is
energy_error = |total - initial total - input| / max(initial total + input so far).
"""

from __future__ import annotations

import numpy as np

from .diagnostics import free_surface_velocity, make_probes, probe_velocity
from .kernels.state import GUARD_E0, GUARD_SCALE, LEDGER

ENERGY_TERMS = tuple(name for name, _, _ in LEDGER)
SERIES = ("free_surface_velocity", *ENERGY_TERMS, "energy_error", "damage_fraction")


def energy_error(energies: dict, e0: float | None, e_scale: float) -> tuple[float, float, float]:
    """(error, initial total, scale) of one sample of the ledger (``e0`` None: the first)."""
    total = 0.0
    work = 0.0
    for name, kind, _ in LEDGER:
        if kind == "input":
            work += energies[name]
        else:
            total += energies[name]
    if e0 is None:
        e0 = total
    e_scale = max(e_scale, e0 + work, 1e-300)
    return abs(total - e0 - work) / e_scale, e0, e_scale


class Recorder:
    """Collects samples of a Simulation; ``arrays()`` gives the dataset's time series."""

    def __init__(self, sim):
        scene = sim.scene
        self.probes = make_probes(scene, scene.n_probes) if scene.n_probes > 0 else None
        self.time: list[float] = []
        self.columns: dict[str, list[float]] = {k: [] for k in SERIES}
        self.probe_velocity: list[np.ndarray] = []
        self.probe_stress: list[np.ndarray] = []

    def sample(self, sim) -> float:
        """Record the present state; returns its energy error.

        The initial total and the error's running scale live in the simulation's guard array,
        which the checks inside the compiled loop update too: one state for both."""
        en = sim.energies()
        guard = sim.guard
        e0 = guard[GUARD_E0] if self.time else None
        err, guard[GUARD_E0], guard[GUARD_SCALE] = energy_error(en, e0, guard[GUARD_SCALE])
        cols = self.columns
        self.time.append(sim.time)
        cols["free_surface_velocity"].append(free_surface_velocity(sim.vx, sim.scene.rear_idx))
        for key, value in en.items():
            cols[key].append(value)
        cols["energy_error"].append(err)
        cols["damage_fraction"].append(sim.damage_fraction())
        if self.probes is not None:
            self.probe_velocity.append(probe_velocity(sim.vx, self.probes))
            self.probe_stress.append(sim.probe_stress(self.probes))
        return err

    def arrays(self) -> tuple[dict, dict]:
        """(data, coords) of the time series."""
        data = {k: np.array(v) for k, v in self.columns.items()}
        coords = {"time": np.array(self.time)}
        if self.probes is not None:
            data["probe_velocity"] = np.array(self.probe_velocity).T
            data["probe_stress"] = np.array(self.probe_stress).T
            coords["probe"] = self.probes.depth
        return data, coords
