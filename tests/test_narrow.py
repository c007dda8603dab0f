"""The narrow-lattice path (issue 22, item 2): a lattice of fewer than ``FUSE_COLS`` columns runs
its rows fused into one loop per direction (``bonds._chunk_fused``), and a scene of fewer than
``SERIAL_BELOW`` particles runs the parallel kernels' loops serially (``jit.serial``). Both are
only faster: a run gives the same bits with the row-by-row bond pass, and serial loops give the
parallel ones' bits (tests/test_parallel.py runs the crushed case, above SERIAL_BELOW, on one and
on two threads; the tiny case below it runs serially)."""

import pytest
from helpers import CRUSHED, TINY, assert_same

import lsmstudy
from lsmstudy.kernels.jit import SERIAL_BELOW
from lsmstudy.kernels.state import FUSE_COLS
from lsmstudy.model.case import resolve_case
from lsmstudy.model.scene import build_scene
from lsmstudy.run import state as run_state
from lsmstudy.run.simulation import Simulation

CASES = {
    # settled end, contacts, fracture, bond dashpots: 10 columns
    "tiny porous flyer": TINY,
    # 91 % of bonds broken (the exact path and breaking bonds in the scalar pass), friction,
    # rotation, three probes: 12 columns
    "crushed": CRUSHED,
    # a flyer of another material (its rows have their own springs: groups of their own), odd
    # columns (7), a porous target
    "copper flyer": {
        "sample": {"length": 0.3e-3, "width": 0.07e-3, "particle_diameter": 10e-6},
        "drive": {"kind": "flyer", "thickness": 0.1e-3, "velocity": 500.0, "material": "copper"},
        "voids": {"porosity": 0.15, "diameter": 20e-6},
        "numerics": {"end_time": 50e-9},
        "outputs": {"n_probes": 1},
        "seed": 5,
    },
    # a piston: no flyer rows, no fracture, rotation off, dashpots, an absorbing rear; 31
    # columns (the widest fused lattice) and a dense sample at its full width (no strip)
    "piston, 31 columns": {
        "sample": {
            "length": 0.2e-3,
            "width": 0.31e-3,
            "particle_diameter": 10e-6,
            "rear": "absorbing",
        },  # fmt: skip
        "drive": {"kind": "piston", "velocity": 150.0},
        "fracture": {"criterion": "none"},
        "numerics": {"end_time": 30e-9, "rotation": False, "strip": "off"},
        "outputs": {"n_probes": 2},
    },
}


def lattice(case) -> tuple[int, int, int]:
    """(columns, particles, Slots.fuse_cols) of a case's simulation."""
    sim = Simulation(build_scene(resolve_case(case)), threads=1)
    return sim.slots.n_cols, sim.particles.x.size, sim.slots.fuse_cols


@pytest.mark.parametrize("name", list(CASES))
def test_fused_rows_give_the_row_by_row_bond_pass_to_the_bit(name, monkeypatch):
    case = CASES[name]
    n_cols, _, fuse_cols = lattice(case)
    assert n_cols < fuse_cols == FUSE_COLS  # the fused path is the one taken
    fused = lsmstudy.simulate(case, threads=1)
    monkeypatch.setattr(run_state, "FUSE_COLS", 0)  # every lattice row by row
    assert lattice(case)[2] == 0
    rows = lsmstudy.simulate(case, threads=1)
    assert fused.sizes["time"] > 10
    assert fused.attrs["status"] == "ok"
    assert_same(fused, rows)


def test_the_crushed_case_runs_parallel_on_two_threads():
    # tests/test_parallel.py compares it on one and on two threads: serial loops against
    # parallel ones only if it is above SERIAL_BELOW
    _, n, _ = lattice(CRUSHED)
    assert n >= SERIAL_BELOW
