"""The kernels compiled per variant, (rotation, damping): ``kernels.bonds.bond_pass_for`` links
one of the four bond passes where the flags are literals (``kernels.jit.call_literal``), and a
run compiles only its own variant (``run.simulate.warm_up``)."""

import inspect

import numpy as np
import pytest
from numba import types

from lsmstudy.kernels import bonds, integrate
from lsmstudy.kernels.jit import call_literal
from lsmstudy.model.case import resolve_case
from lsmstudy.model.scene import build_scene
from lsmstudy.run.simulate import ALL_VARIANTS, DEFAULT_VARIANT, variant, warm_up_case
from lsmstudy.run.simulation import LITERAL, Simulation

ARGS = types.UniTuple(types.float64, 2)  # the bond pass's arguments: their types do not matter


def _closure(fn):
    cells = fn.__closure__ or ()
    return {n: c.cell_contents for n, c in zip(fn.__code__.co_freevars, cells, strict=True)}


@pytest.mark.parametrize("rotation, damping", ALL_VARIANTS)
def test_literal_flags_link_the_one_bond_pass_of_their_variant(rotation, damping):
    impl = bonds._bond_pass_for(
        types.literal(rotation), types.literal(damping), types.float64, ARGS
    )
    held = list(_closure(impl).values())
    assert any(v is bonds.BOND_PASSES[rotation, damping] for v in held)
    others = [p for k, p in bonds.BOND_PASSES.items() if k != (rotation, damping)]
    assert not any(v is p for v in held for p in others)


def test_run_time_flags_choose_among_all_four_at_run_time():
    # damping not given: gamma decides; given as a run-time bool: checked against gamma
    assert bonds._bond_pass_for(types.boolean, types.none, types.float64, ARGS).__name__ == (
        "by_gamma"
    )
    impl = bonds._bond_pass_for(types.boolean, types.boolean, types.float64, ARGS)
    assert impl.__name__ == "checked"
    # a literal rotation alone does not fix the pass either
    impl = bonds._bond_pass_for(types.literal(True), types.boolean, types.float64, ARGS)
    assert impl.__name__ == "checked"


def test_a_damping_flag_that_contradicts_gamma_is_refused():
    # the Python body (NUMBA_DISABLE_JIT) refuses before it runs a pass
    with pytest.raises(ValueError, match="gamma > 0"):
        bonds.bond_pass_for(True, True, 0.0, ())
    with pytest.raises(ValueError, match="gamma > 0"):
        bonds.bond_pass_for(True, False, 1.0, ())
    # and so does the compiled pass of a variant: the damped pass on an undamped scene
    scene = build_scene(resolve_case(warm_up_case(True, False)))
    sim = Simulation(scene)
    assert not sim.damping
    with pytest.raises(ValueError, match="gamma > 0"):
        call_literal(
            bonds.accumulate_bond_forces,
            LITERAL,
            slots=sim.slots,
            particles=sim.particles,
            consts=sim.constants,
            books=sim.books,
            rotation=True,
            fracture=False,
            energy=False,
            damping=True,
        )


def test_call_literal_needs_every_parameter():
    with pytest.raises(TypeError, match="every parameter"):
        call_literal(bonds.accumulate_bond_forces, ("rotation",), rotation=True)


@pytest.mark.parametrize("rotation, damping", ALL_VARIANTS)
def test_the_warm_up_case_of_a_variant_is_that_variant(rotation, damping):
    case = resolve_case(warm_up_case(rotation, damping))
    assert variant(case) == (rotation, damping)
    scene = build_scene(case)
    assert scene.rotation == rotation
    assert (Simulation(scene).constants.gamma > 0.0) == damping


def test_a_default_case_runs_the_default_variant_compiled_for_it():
    case = resolve_case(
        {
            "sample": {"length": 60e-6, "width": 40e-6, "particle_diameter": 10e-6},
            "drive": {"kind": "flyer", "thickness": 20e-6, "velocity": 10.0},
            "numerics": {"end_time": 2e-9},
            "outputs": {"n_probes": 1},
        }
    )
    assert variant(case) == DEFAULT_VARIANT == (True, True)
    sim = Simulation(build_scene(case))
    sim.run(compiled_samples=False)
    # the loop was compiled for rotation and damping as literals (positions in advance's
    # signature), not for run-time flags
    names = list(inspect.signature(integrate.advance.py_func).parameters)
    r, d = names.index("rotation"), names.index("damping")
    literal = [
        s
        for s in integrate.advance.signatures
        if isinstance(s[r], types.BooleanLiteral) and isinstance(s[d], types.BooleanLiteral)
    ]
    assert any(s[r].literal_value and s[d].literal_value for s in literal), (
        integrate.advance.signatures
    )
    assert np.isfinite(sim.x).all()


def test_the_memo_keys_an_array_by_what_numba_types_it_by():
    from numba import typeof

    from lsmstudy.kernels.jit import _memo_key

    base = np.zeros((4, 6))
    ro = base.copy()
    ro.setflags(write=False)
    arrays = [
        base,
        np.ones((4, 6)),  # another array of the same type: the same key
        base.astype(np.float32),
        base.astype(np.int64),
        np.asfortranarray(base),
        base[:, ::2],  # neither C nor F contiguous
        base[0],
        base.ravel(),
        ro,
        np.zeros(5, np.uint8),
    ]
    for a in arrays:
        for b in arrays:
            assert (_memo_key(False, a) == _memo_key(False, b)) == (typeof(a) == typeof(b)), (
                typeof(a),
                typeof(b),
            )
    # scalars by kind, a literal flag by its value too, anything else by identity
    assert _memo_key(True, True) != _memo_key(True, False)
    assert _memo_key(False, True) == _memo_key(False, False)
    assert _memo_key(False, 3) == _memo_key(False, 4) != _memo_key(False, 4.0)
    t = (base,)
    assert _memo_key(False, t) == id(t) != _memo_key(False, (base,))
