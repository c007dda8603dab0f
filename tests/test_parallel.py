"""The contact pass on every core (issue 13): the strip-ordered pair list is complete and race
free, and a heavily fractured porous run is the same to the bit on 1 and on 2 threads."""

import copy

import numba
import numpy as np
import pytest
from helpers import CRUSHED, TIMING

import lsmstudy
from lsmstudy.kernels.state import N_CAND, N_MAIN, N_PAIRS, N_STRIPS
from lsmstudy.model.case import resolve_case
from lsmstudy.model.scene import build_scene
from lsmstudy.run.simulation import Simulation


@pytest.fixture(scope="module")
def crushed():
    sim = Simulation(build_scene(resolve_case(CRUSHED)), threads=1)
    sim.run()
    return sim


def brute_force_pairs(sim) -> set:
    """Every unbonded pair of candidates nearer than d + skin, by testing them all."""
    c, k = sim.contacts, sim.constants
    cand = np.sort(c.cand[: c.counts[N_CAND]])
    x, y = sim.x[cand], sim.y[cand]
    dx = x[:, None] - x[None, :]
    dy = y[:, None] - y[None, :]
    dy -= k.y_period * np.rint(dy / k.y_period)
    near = dx**2 + dy**2 < (k.l0 + k.skin) ** 2
    n = sim.x.size
    bonded = set()
    for b in np.flatnonzero(sim.state == 1):
        i, j = b % n, int(sim.slots.bond_j[b])
        bonded.add((min(i, j), max(i, j)))
    out = set()
    for a, b in zip(*np.nonzero(np.triu(near, 1)), strict=True):
        i, j = int(cand[a]), int(cand[b])
        if (min(i, j), max(i, j)) not in bonded:
            out.add((min(i, j), max(i, j)))
    return out


def test_the_crushed_case_is_in_the_regime(crushed):
    # most bonds broken, most particles candidates, many strips and rebuilds: what the
    # parallel pass is for
    assert crushed.damage_fraction() > 0.5
    assert crushed.counts[N_STRIPS] > 16 and crushed.n_rebuilds > 10
    assert crushed.counts[N_CAND] > 0.5 * np.count_nonzero(crushed.scene.present)


def check_pair_list(sim):
    """The rebuilt list holds exactly the brute-force pairs, each once, and strips of one
    parity share no particle (the condition for running them in parallel without atomics)."""
    sim.recompute_forces()  # rebuilds the list from the present state
    c = sim.contacts
    n = int(c.counts[N_PAIRS])
    assert c.counts[N_MAIN] == n
    listed = [(min(i, j), max(i, j)) for i, j in zip(c.pair_i[:n], c.pair_j[:n], strict=True)]
    assert len(listed) == len(set(listed))  # each pair once
    assert set(listed) == brute_force_pairs(sim)
    start = c.strip_start[: c.counts[N_STRIPS] + 1]
    assert start[0] == 0 and start[-1] == n and np.all(np.diff(start) >= 0)
    for parity in (0, 1):
        owner = {}
        for s in range(parity, start.size - 1, 2):
            for q in range(start[s], start[s + 1]):
                for p in (int(c.pair_i[q]), int(c.pair_j[q])):
                    assert owner.setdefault(p, s) == s, (p, owner[p], s)


def test_a_rebuild_lists_every_near_unbonded_pair_once_in_race_free_strips(crushed):
    check_pair_list(crushed)


@pytest.mark.parametrize("width", [32e-6, 40e-6])
def test_narrow_strips_one_and_three_cells_across(width):
    # 32 um holds two cells of d + skin across (not periodic in the cells: one column), 40 um
    # three (periodic, every cell a neighbour of every other)
    case = copy.deepcopy(CRUSHED)
    case["sample"]["width"] = width
    case["voids"] = {"porosity": 0.0}
    case["numerics"]["end_time"] = 20e-9
    sim = Simulation(build_scene(resolve_case(case)), threads=1)
    sim.run()
    assert sim.counts[N_CAND] > 50
    check_pair_list(sim)


def test_strips_capped_by_their_array_widen_and_stay_exact(crushed):
    sim = copy.deepcopy(crushed)
    for m in (1, 2, 3, 5):
        sim.contacts = sim.contacts._replace(
            strip_start=np.zeros(m + 1, np.int64), strip_part=np.zeros(m), strip_min=np.zeros(m + 1)
        )
        check_pair_list(sim)
        assert sim.counts[N_STRIPS] == m


def test_measuring_for_a_sample_leaves_the_trajectory_unchanged(crushed):
    a, b = copy.deepcopy(crushed), copy.deepcopy(crushed)
    for _ in range(40):
        a.advance(1)
        b.advance(1, measure=True)
    for name in ("x", "y", "vx", "vy", "omega", "state"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.acc, b.acc)


def test_a_crushed_porous_run_is_bit_for_bit_identical_on_one_and_two_threads(monkeypatch):
    monkeypatch.setenv("LSMSTUDY_GOVERNOR", "0")  # hold 2 threads (run.threads.Governor)
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.fail("this test needs numba to have at least 2 threads")
    a = lsmstudy.simulate(CRUSHED, threads=1)
    b = lsmstudy.simulate(CRUSHED, threads=2)
    assert float(a["damage_fraction"][-1]) > 0.5
    for name in a.data_vars:
        if name in TIMING:
            continue
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_a_damped_crushed_run_is_bit_for_bit_identical_on_one_and_two_threads(monkeypatch):
    monkeypatch.setenv("LSMSTUDY_GOVERNOR", "0")  # hold 2 threads (run.threads.Governor)
    # the bond dashpots act in the parallel bond pass and their work is booked per chunk in
    # the kick (issue 18): the same bits on any number of threads
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.fail("this test needs numba to have at least 2 threads")
    case = copy.deepcopy(CRUSHED)
    case["numerics"].update(damping_ratio=0.05, end_time=30e-9)
    a = lsmstudy.simulate(case, threads=1)
    b = lsmstudy.simulate(case, threads=2)
    assert float(a["damping_energy"][-1]) > 0 and float(a["damage_fraction"][-1]) > 0.1
    for name in a.data_vars:
        if name in TIMING:
            continue
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_a_sample_from_the_force_pass_equals_the_state_s_own_numbers(crushed):
    # the step before a sample measures the bonds' strain energy, shortest bond and the probes'
    # rows' virial in its force pass; a sample without it computes them from the positions (the
    # exact path, and the probes' slots one by one). Both must give what the state's own
    # (plain, serial) methods give
    from reference import free_surface_velocity, probe_velocity

    from lsmstudy.kernels.state import MEASURED, N_STEPS
    from lsmstudy.run.recorder import Recorder

    sim = copy.deepcopy(crushed)
    rec = Recorder(sim)
    assert rec.probe_arrays.row_start[-1] > 0  # the probes are whole rows: the fast path is taken
    sim.advance(3, measure=True)
    assert sim.counts[MEASURED] == sim.counts[N_STEPS]
    energies = sim.energies()
    stress = sim.probe_stress(rec.probes)
    assert np.abs(stress).max() > 1e6  # the probes carry stress (Pa)
    for fresh in (False, True):
        if fresh:
            sim.counts[MEASURED] = -1
        rec.sample(sim)
        for name, value in energies.items():
            np.testing.assert_allclose(rec.columns[name][-1], value, rtol=1e-12, err_msg=name)
        assert rec.columns["damage_fraction"][-1] == sim.damage_fraction()
        assert rec.columns["free_surface_velocity"][-1] == free_surface_velocity(
            sim.vx, sim.scene.rear_idx
        )
        np.testing.assert_allclose(rec.probe_stress[-1], stress, rtol=1e-12)
        np.testing.assert_allclose(rec.probe_velocity[-1], probe_velocity(sim.vx, rec.probes))
        assert rec.min_separation == pytest.approx(sim.min_separation(), rel=1e-14)
        assert rec.finite
    sim.vy[7] = np.nan
    rec.sample(sim)
    assert not rec.finite
