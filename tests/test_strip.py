"""The narrowest periodic strip (issue 22, item 6; lsmstudy.model.strip, run.strip): a scene
with nothing random across its width runs on a few columns and reports the whole width's
outputs."""

import copy

import numpy as np
import pytest

import lsmstudy
from lsmstudy.model import strip as strip_mod
from lsmstudy.model.case import CaseError, case_identity, resolve_case
from lsmstudy.model.scene import build_scene, case_strip, describe
from lsmstudy.model.strip import plan_strip, strip_case, strip_columns
from lsmstudy.run.dataset import VARIABLES
from lsmstudy.run.strip import (
    COORDS,
    KEEP,
    NEVER,
    RUN,
    SCALE,
    TILE_BOND,
    TILE_PARTICLE,
    check_strip,
)

# dense, fracturing (a crushed face and a spall), a trap-free rear: 12 columns, a strip of 3
DENSE = {
    "sample": {"length": 0.4e-3, "width": 0.12e-3, "particle_diameter": 10e-6},
    "drive": {"kind": "flyer", "thickness": 0.15e-3, "velocity": 600.0},
    "outputs": {"n_probes": 3, "snapshots": 2},
}
RTOL = 1e-9
# a variable that vanishes by symmetry holds round-off only: compared on the scale of its
# companion (y-velocities are zero in a y-uniform scene, to some 1e-13 of the x-velocities)
SCALE_OF = {"snapshot_velocity_y": "snapshot_velocity_x"}


def _with(case, **keys):
    out = copy.deepcopy(case)
    for dotted, value in keys.items():
        section, key = dotted.split("__")
        out.setdefault(section, {})[key] = value
    return out


def test_strip_columns_divide_the_width():
    assert strip_columns(20) == 4
    assert strip_columns(12) == 3
    assert strip_columns(10) == 5
    assert strip_columns(9) == 3
    assert strip_columns(23) == 23  # prime: no narrower strip tiles it
    assert strip_columns(4) == 4
    assert strip_columns(3) == 3


def test_every_output_variable_has_a_rule():
    rules = KEEP | SCALE | RUN | TILE_PARTICLE | TILE_BOND | NEVER | COORDS
    placed = [KEEP, SCALE, RUN, TILE_PARTICLE, TILE_BOND, NEVER]
    assert set(VARIABLES) - {"particle"} <= rules | {"broken_bond", "snapshot"}
    for a in range(len(placed)):
        for b in range(a + 1, len(placed)):
            assert not placed[a] & placed[b]
    undeclared = set(VARIABLES) - rules
    assert not undeclared - {"time", "probe", "depth", "void", "broken_bond"}


@pytest.mark.parametrize(
    "keys",
    [
        {"voids__porosity": 0.05, "voids__diameter": 30e-6},
        {"grains__size": 40e-6},
        {"fracture__weibull_modulus": 5.0},
        {"numerics__strip": "off"},
    ],
    ids=["porous", "grained", "disordered", "off"],
)
def test_what_is_not_reduced(keys):
    case = resolve_case(_with(DENSE, **keys))
    assert case_strip(case) is None
    size = describe(case)
    assert size["run_sites"] == size["n_sites"]


def test_the_key_is_neutral_at_its_default():
    default = resolve_case(DENSE)
    assert default["numerics"]["strip"] == "auto"
    assert "strip" not in case_identity(default)["numerics"]
    off = resolve_case(_with(DENSE, numerics__strip="off"))
    assert case_identity(off)["numerics"]["strip"] == "off"
    with pytest.raises(CaseError):
        resolve_case(_with(DENSE, numerics__strip="on"))


def test_describe_counts_the_strip():
    case = resolve_case(DENSE)
    size = describe(case)
    assert (size["n_cols"], size["strip_columns"]) == (12, 3)
    assert size["run_sites"] * 4 == size["n_sites"]


def _compare(a, b, name):
    x, y = np.asarray(a[name].values), np.asarray(b[name].values)
    assert x.shape == y.shape, name
    if x.dtype == np.float32:
        rtol = 4 * float(np.finfo(np.float32).eps)
    else:
        rtol = RTOL
    ref = np.asarray(b[SCALE_OF.get(name, name)].values)
    finite = np.abs(ref[np.isfinite(ref)]) if ref.dtype.kind == "f" else np.abs(ref)
    scale = float(finite.max()) if finite.size else 0.0
    ok = np.isclose(x, y, rtol=rtol, atol=rtol * scale, equal_nan=True)
    assert ok.all(), f"{name}: {np.count_nonzero(~ok)} of {x.size} differ"


@pytest.fixture(scope="module")
def strip_and_full():
    return lsmstudy.simulate(DENSE, threads=1), lsmstudy.simulate(
        _with(DENSE, numerics__strip="off"), threads=1
    )


def test_a_dense_fracturing_case_on_its_strip_is_the_full_width(strip_and_full):
    strip, full = strip_and_full
    assert strip.attrs["used.numerics.strip"] == "true"
    assert strip.attrs["used.numerics.strip_columns"] == 3
    assert strip.attrs["used.numerics.strip_copies"] == 4
    assert full.attrs["used.numerics.strip"] == "false"
    assert float(full.damage_fraction[-1]) > 0.01  # it fractures
    assert int(full.n_spall_planes) + float(full.compressive_damaged_depth > 0) > 0
    assert set(strip.data_vars) == set(full.data_vars)
    assert set(strip.coords) == set(full.coords)
    for name in sorted(set(full.variables) - RUN):
        _compare(strip, full, name)
    assert strip.attrs["end_reason"] == full.attrs["end_reason"]
    assert strip.attrs["spall"] == full.attrs["spall"]
    assert strip.attrs["end_time"] == pytest.approx(full.attrs["end_time"], rel=RTOL)
    # what the run used is the same, but for the strip's own record of itself
    used = {
        k for k in full.attrs if k.startswith("used.") and not k.startswith("used.numerics.strip")
    }
    for key in used:
        a, b = strip.attrs[key], full.attrs[key]
        assert a == (pytest.approx(b, rel=RTOL) if isinstance(b, float) else b), key
    assert strip.attrs["case"] == full.attrs["case"].replace('"strip": "off"', '"strip": "auto"')


def test_the_strip_runs_fewer_particles(strip_and_full):
    strip, full = strip_and_full
    assert int(strip.n_particles) == int(full.n_particles)
    # the loop's throughput is the strip's own: a quarter of the particles in the same steps
    assert float(strip.loop_time) < float(full.loop_time)


def test_check_strip_refuses_columns_that_broke_apart():
    from lsmstudy.run.simulation import Simulation

    case = resolve_case(DENSE)
    strip = case_strip(case)
    sim = Simulation(build_scene(strip_case(case, strip)))
    assert check_strip(sim, strip) is None
    lat = sim.scene.lattice
    target = np.flatnonzero(sim.scene.is_target)[5]  # one target particle's row bond
    sim.slots.state[target] = 0
    sim.slots.break_step[target] = 7
    assert lat.n_cols == 3
    assert "did not all break alike" in check_strip(sim, strip)


def test_a_refused_strip_runs_the_full_width(monkeypatch):
    import lsmstudy.run.simulate as simulate_mod

    small = {
        "sample": {"length": 0.1e-3, "width": 0.06e-3, "particle_diameter": 10e-6},
        "drive": {"kind": "flyer", "thickness": 0.04e-3, "velocity": 50.0},
        "numerics": {"end_time": 5e-9},
        "outputs": {"n_probes": 1},
    }
    monkeypatch.setattr(simulate_mod, "check_strip", lambda sim, strip: "a test's reason")
    ds = lsmstudy.simulate(small, threads=1)
    assert ds.attrs["used.numerics.strip"] == "false"
    assert ds.attrs["used.numerics.strip_note"] == "a test's reason"
    assert ds.sizes["particle"] == 13 * 6  # the full width's target particles


def test_plan_strip_for_a_width_without_a_divisor():
    case = resolve_case(_with(DENSE, sample__width=0.13e-3))  # 13 columns: prime
    assert plan_strip(case, 13, 10e-6) is None
    assert strip_mod.strip_columns(13) == 13
