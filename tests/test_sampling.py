"""The auto output interval (issue 22's sampling decision): 1/400 of the free-surface record,
never finer than one lattice transit d / c_L; with an auto end, after the record, samples only
at the end-state checks. An interval the study file gives is kept, over the whole run."""

import math

import numpy as np
import pytest
from helpers import TINY

from lsmstudy.model.case import resolve_case
from lsmstudy.model.clock import auto_output_interval, record_duration
from lsmstudy.model.scene import build_scene
from lsmstudy.run import recorder
from lsmstudy.run.simulation import Simulation


def scene(case):
    return build_scene(resolve_case(case))


def test_the_interval_is_a_400th_of_the_record_but_never_below_one_transit():
    tiny = scene(TINY)
    transit = tiny.springs.d / tiny.springs.c_l
    record = record_duration(tiny.length, tiny.flyer_length, tiny.springs.c_l)
    assert record < 400 * transit  # some 72 transits: the floor holds
    # in whole steps, not short of a transit (at C = 0.1 dt is a little under 0.1 transit)
    steps = math.ceil(transit / tiny.dt - 0.02)
    assert tiny.output_interval == pytest.approx(steps * tiny.dt, rel=1e-12)
    assert steps == 10 and tiny.output_interval > 0.99 * transit
    for c in (0.3, 0.4):  # round() would sample every 3 and 2 steps: 0.9 and 0.8 transit
        coarse = scene({**TINY, "numerics": {"time_step_factor": c}})
        n = round(coarse.output_interval / coarse.dt)
        assert n == {0.3: 4, 0.4: 3}[c] and n * coarse.dt >= transit * (1 - 0.02 * c)
    assert tiny.sparse_settling
    # a long scene: its record is over 400 transits, 1/400 of it is the interval
    long = {
        **TINY,
        "sample": {**TINY["sample"], "length": 3e-3, "width": 0.04e-3},
        "drive": {**TINY["drive"], "thickness": 1e-3},
        "voids": {"porosity": 0.0},
    }
    big = scene(long)
    record = record_duration(big.length, big.flyer_length, big.springs.c_l)
    assert record > 400 * transit
    assert big.output_interval == pytest.approx(record / 400, rel=1e-12)
    assert auto_output_interval(record, big.springs.d, big.springs.c_l) == big.output_interval
    # the study file's interval is kept (a multiple of dt no finer than dt), and sampled
    # over the whole run; an explicit end samples its whole run too
    given = scene({**TINY, "outputs": {"n_probes": 1, "output_interval": 0.3 * transit}})
    assert given.output_interval == pytest.approx(0.3 * transit)
    assert not given.sparse_settling
    ended = scene({**TINY, "numerics": {"end_time": 50e-9}})
    assert 50e-9 / 400 < transit  # the floor: in whole steps of this run's dt
    assert ended.output_interval == pytest.approx(math.ceil(transit / ended.dt - 0.02) * ended.dt)
    assert not ended.sparse_settling


def sample_steps(case, compiled: bool, monkeypatch):
    if not compiled:
        monkeypatch.setattr(recorder, "COMPILED_UP_TO", -1)
    sim = Simulation(scene(case), threads=1)
    out = sim.run(compiled_samples=compiled)
    sc = sim.scene
    steps = np.rint(np.asarray(out["coords"]["time"]) / sc.dt).astype(int)
    return sc, steps, sim.step, out


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled samples", "python samples"])
def test_after_the_record_an_auto_run_samples_at_its_checks_only(compiled, monkeypatch):
    sc, steps, last, _ = sample_steps(TINY, compiled, monkeypatch)
    per_sample = max(1, round(sc.output_interval / sc.dt))
    per_check = max(1, round(sc.settle_window / 4 / sc.dt))
    n_record = math.ceil(sc.end_time / sc.dt - 1e-9)
    assert per_sample > 1 and last > n_record + per_check  # it settled some checks later
    record, after = steps[steps <= n_record], steps[steps > n_record]
    # the record: every output interval from the start, and its last step
    expected = list(range(0, n_record + 1, per_sample))
    if expected[-1] != n_record:
        expected.append(n_record)
    assert record.tolist() == expected
    # then the checks (multiples of per_check) and the end
    checks = list(range((n_record // per_check + 1) * per_check, last + 1, per_check))
    if not checks or checks[-1] != last:
        checks.append(last)
    assert after.tolist() == checks
    assert len(after) < (last - n_record) / per_sample / 4  # far fewer than before


def test_the_study_files_interval_samples_the_whole_run(monkeypatch):
    sc0 = scene(TINY)
    given = {**TINY, "outputs": {"n_probes": 1, "output_interval": 5 * sc0.dt}}
    sc, steps, last, _ = sample_steps(given, True, monkeypatch)
    per_sample = round(sc.output_interval / sc.dt)
    assert per_sample == 5
    expected = list(range(0, last + 1, per_sample))
    if expected[-1] != last:
        expected.append(last)
    assert steps.tolist() == expected


def test_the_report_finds_where_a_runs_samples_thin_out(monkeypatch):
    from lsmstudy.analysis.report import sparse_from

    assert sparse_from(np.arange(50.0)) == 49  # uniform: drawn as one line
    t = np.concatenate([np.arange(0.0, 30.0), [29.5], 29.5 + 8.0 * np.arange(1, 6)])
    assert sparse_from(t) == 30  # the record's last sample (a short gap), then the checks
    # an auto run's own samples: the record's end, then the checks
    _, steps, _, _ = sample_steps(TINY, True, monkeypatch)
    sc = scene(TINY)
    n_record = math.ceil(sc.end_time / sc.dt - 1e-9)
    assert steps[sparse_from(steps.astype(float))] == n_record
