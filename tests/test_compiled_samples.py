"""Samples inside the compiled loop (issue 11, small scenes: ``Recorder.advance``,
``kernels.record``) give the datasets of the Python samples to the bit, through ``simulate``,
and fail a case where the Python samples fail it, with the same message at the same time."""

import numpy as np
import pytest
from helpers import CRUSHED, TIMING, TINY

import lsmstudy
from lsmstudy.model.case import resolve_case
from lsmstudy.model.scene import build_scene
from lsmstudy.run import recorder
from lsmstudy.run.simulation import GUARD_EVERY, Simulation
from lsmstudy.run.validity import ModelValidityError

CASES = {
    # the tiny cases of benchmarks/study.py --many: auto end (settled), contacts, fracture
    "tiny porous flyer": TINY,
    # crushed: most bonds break, the pair buffers grow inside the loop; three probes
    "crushed, friction, rotation": CRUSHED,
    # a piston, no fracture nor rotation, dashpots, an absorbing rear, no probes, an odd
    # interval (the end is no sample step), and snapshots (the loop stops on their steps)
    "piston, damping, no probes, snapshots": {
        "sample": {
            "length": 0.25e-3,
            "width": 0.08e-3,
            "particle_diameter": 10e-6,
            "rear": "absorbing",
        },  # fmt: skip
        "drive": {"kind": "piston", "velocity": 150.0},
        "fracture": {"criterion": "none"},
        "numerics": {"end_time": 41.3e-9, "damping_ratio": 0.05, "rotation": False},
        "outputs": {"n_probes": 0, "output_interval": 1.37e-9, "snapshots": 3},
    },
}


def python_samples(monkeypatch) -> None:
    """Every scene takes its samples in Python (the path of large scenes)."""
    monkeypatch.setattr(recorder, "COMPILED_UP_TO", -1)


def assert_same(a, b) -> None:
    assert set(a.variables) == set(b.variables)
    for name in a.variables:
        if name in TIMING:
            continue
        x, y = np.asarray(a[name].values), np.asarray(b[name].values)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y, equal_nan=True), name
    keys = {k for k in a.attrs if not k.startswith("run_")}
    assert keys == {k for k in b.attrs if not k.startswith("run_")}
    for key in keys:
        assert np.array_equal(a.attrs[key], b.attrs[key]), key


@pytest.mark.parametrize("name", list(CASES))
def test_compiled_samples_give_the_python_samples_dataset(name, monkeypatch):
    case = CASES[name]
    grown = []
    grow = Simulation._grow_pairs

    def counted(self):
        grown.append(self.step)
        grow(self)

    monkeypatch.setattr(Simulation, "_grow_pairs", counted)
    fast = lsmstudy.simulate(case, threads=1)
    if name.startswith("crushed"):
        assert any(step > 0 for step in grown)  # buffers grown inside the compiled loop
    python_samples(monkeypatch)
    slow = lsmstudy.simulate(case, threads=1)
    assert fast.sizes["time"] > 10
    assert_same(fast, slow)


def test_small_scenes_sample_inside_the_compiled_loop(monkeypatch):
    """simulate takes the compiled path for the tiny case (else the test above compares the
    Python path with itself), and the Python path where the scene is above the threshold."""
    calls = []
    advance = recorder.Recorder.advance

    def spy(self, *args):
        calls.append(args[1])
        return advance(self, *args)

    monkeypatch.setattr(recorder.Recorder, "advance", spy)
    ds = lsmstudy.simulate(TINY, threads=1)
    assert calls and calls[-1] == int(ds.n_steps)
    calls.clear()
    python_samples(monkeypatch)
    lsmstudy.simulate(TINY, threads=1)
    assert not calls


def failure(case, monkeypatch, compiled: bool) -> ModelValidityError:
    if not compiled:
        python_samples(monkeypatch)
    with pytest.raises(ModelValidityError) as err:
        lsmstudy.simulate(case, threads=1)
    monkeypatch.undo()
    return err.value


@pytest.mark.parametrize(
    "edit, status, step",
    [
        # at the first sample after the start
        ({"numerics": {"energy_tolerance": 1e-14}}, "energy_error", "first sample"),
        # samples far apart: the energy guard inside the loop (every 256 steps) stops it first
        (
            {"numerics": {"energy_tolerance": 1e-14}, "outputs": {"output_interval": 80e-9}},
            "energy_error",
            GUARD_EVERY,
        ),  # fmt: skip
        # far beyond what the lattice can carry
        (
            {"drive": {"kind": "flyer", "thickness": 0.1e-3, "velocity": 2.5e4}},
            "interpenetration",
            None,
        ),  # fmt: skip
    ],
)
def test_compiled_samples_fail_a_case_as_the_python_samples_do(edit, status, step, monkeypatch):
    from lsmstudy.model import clock

    case = {**TINY, **edit, "outputs": {**TINY["outputs"], **edit.get("outputs", {})}}
    with pytest.MonkeyPatch.context() as bound:
        # the 25 km/s flyer is refused before it runs (clock.MAX_IMPACT_STRAIN): bypassed on
        # purpose, to reach the run's own interpenetration guard
        bound.setattr(clock, "MAX_IMPACT_STRAIN", float("inf"))
        fast = failure(case, monkeypatch, True)
        slow = failure(case, monkeypatch, False)
        scene = build_scene(resolve_case(case))
    assert (fast.status, fast.time, str(fast)) == (slow.status, slow.time, str(slow))
    assert fast.status == status
    if step == "first sample":
        step = round(scene.output_interval / scene.dt)
    if step is not None:
        assert fast.time == step * scene.dt
