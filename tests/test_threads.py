"""Threads that never make a run slower (issue 22 item 5): the loop's governor
(run.threads.Governor) keeps the faster of the requested count and one thread, and a run whose
count changes between segments is the same to the bit as one on one thread."""

import copy

import numba
import numpy as np
import pytest
from helpers import CRUSHED, TIMING

import lsmstudy
from lsmstudy.run.threads import Governor, free_cores


def simulated_run(governor: Governor, cost: dict, n_steps: int, segment: int = 100) -> float:
    """Drive the governor as Simulation.run does, on a machine where a step costs ``cost[n]``
    seconds on n threads; returns the run's total seconds."""
    step, total = 0, 0.0
    while step < n_steps:
        target = governor.plan(step, min((step // segment + 1) * segment, n_steps))
        seconds = (target - step) * cost[governor.count()]
        governor.record(step, target, seconds)
        total += seconds
        step = target
    return total


@pytest.mark.parametrize("n_steps", [2_000, 20_000, 200_000])
def test_on_a_loaded_machine_the_run_is_not_slower_than_on_one_thread(n_steps):
    # measured here: two threads 25 to 38 times slower than one while a process held a core
    loaded = {1: 1.0, 2: 30.0}
    for start in (1, 2):
        total = simulated_run(Governor(2, start=start), loaded, n_steps)
        one = n_steps * loaded[1]
        # what the probes cost: a shrinking share (4-step probes, spaced 1024, 2048, ... steps);
        # started on two threads (free_cores misjudged), the first steps and probes cost more
        bound = 1.10 if start == 1 or n_steps > 10_000 else 1.25
        assert total <= one * bound, (start, total / one)


def test_on_a_quiet_machine_the_run_keeps_its_threads():
    quiet = {1: 1.0, 2: 0.55}
    g = Governor(2, start=2)
    total = simulated_run(g, quiet, 20_000)
    assert total <= 1.05 * 20_000 * quiet[2]
    assert g.current == 2 and g.mean_threads() > 1.95
    # started on one thread by a momentary load, it moves to two at its first probe
    g = Governor(2, start=1)
    total = simulated_run(g, quiet, 20_000)
    assert g.current == 2 and total <= 1.05 * 20_000 * quiet[2]


@pytest.mark.parametrize("segment", [1, 2, 3])
def test_a_probe_over_segments_shorter_than_itself_still_ends(segment):
    # the Python-samples path stops every per_sample steps (1, 2 or 3 for some scenes): a probe
    # is then made of several segments, and must end, not hold the probed count for the run
    quiet = {1: 1.0, 2: 0.55}
    g = Governor(2, start=2)
    total = simulated_run(g, quiet, 20_000, segment=segment)
    assert g.current == 2 and g.mean_threads() > 1.95
    assert total <= 1.05 * 20_000 * quiet[2]
    loaded = {1: 1.0, 2: 30.0}
    g = Governor(2, start=1)
    total = simulated_run(g, loaded, 20_000, segment=segment)
    assert g.current == 1 and total <= 1.10 * 20_000


def test_a_load_that_comes_and_goes_is_followed():
    g = Governor(2, start=2)
    step, n = 0, 40_000
    on_two = []
    while step < n:
        loaded = 10_000 <= step < 20_000
        cost = {1: 1.0, 2: 30.0 if loaded else 0.55}
        target = g.plan(step, min(step + 100, n))
        g.record(step, target, (target - step) * cost[g.count()])
        on_two.append((step, g.count()))
        step = target
    during = [c for s, c in on_two if 11_000 <= s < 20_000]
    after = [c for s, c in on_two if 25_000 <= s]
    assert np.mean(np.array(during) == 1) > 0.95  # left two threads within 1,000 steps
    assert np.mean(np.array(after) == 2) > 0.95  # and came back within 5,000 (the backoff)


def test_held_and_single_thread_governors_never_probe(monkeypatch):
    assert not Governor(1).active
    monkeypatch.setenv("LSMSTUDY_GOVERNOR", "0")
    g = Governor(2)
    assert not g.active and g.plan(0, 1_000) == 1_000 and g.mean_threads() == 2


def test_free_cores_is_a_count_of_this_machine_s_cores():
    free = free_cores()
    assert 0.0 <= free <= (numba.config.NUMBA_NUM_THREADS or 1) + 1e-9


def test_a_run_that_switches_threads_every_few_steps_is_bit_identical_to_one_thread(
    monkeypatch,
):
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.fail("this test needs numba to have at least 2 threads")
    case = copy.deepcopy(CRUSHED)
    case["numerics"]["end_time"] = 30e-9
    a = lsmstudy.simulate(case, threads=1)
    # every probe wins (margin 0) and comes every 4 + 16 steps: the count changes often
    monkeypatch.setattr(Governor, "MARGIN", 0.0)
    monkeypatch.setattr(Governor, "REPROBE_STEPS", 16)
    monkeypatch.setattr(Governor, "_start", lambda self: 2)
    b = lsmstudy.simulate(case, threads=2)
    assert 1.2 < b.attrs["threads"] < 1.8  # both counts ran a large share of the steps
    assert float(a["damage_fraction"][-1]) > 0.1
    for name in a.data_vars:
        if name not in TIMING:
            np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
