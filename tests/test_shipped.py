"""Every study file shipped in studies/ plans with its own command (issue 32): a default that
moves under a shipped file (the damped default's stability limit fell below the accuracy
studies' typed time step, and `make accuracy` could not run) fails here, not in a user's run.
Nothing runs: each command's --plan (or `plan`) builds and costs every case."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from lsmstudy.cli import app
from lsmstudy.study.header import parse_toml, read_text

STUDIES = Path(__file__).resolve().parents[1] / "studies"
FILES = sorted(p for p in STUDIES.rglob("*.toml") if "results" not in p.parts)


def command_of(path: Path) -> list[str]:
    """The command a file of this kind is planned with, by its sections."""
    data = parse_toml(path, read_text(path))
    if "converge" in data:
        return ["converge", str(path), "--plan"]
    if "calibrate" in data:
        return ["calibrate", str(path), "--plan"]
    if "explore" in data:
        return ["explore", str(path), "--plan"]
    return ["plan", str(path)]


def test_every_kind_is_shipped():
    kinds = {command_of(p)[0] for p in FILES}
    assert kinds == {"plan", "converge", "calibrate", "explore"}, kinds
    assert len(FILES) >= 20


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(STUDIES)) for p in FILES])
def test_a_shipped_study_file_plans(path):
    res = CliRunner().invoke(app, command_of(path))
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    assert res.exit_code == 0, res.output
    assert "about" in res.output or "cost" in res.output, res.output


def test_the_accuracy_studies_take_their_top_time_step_from_the_limit():
    """C = "limit" is 0.98 of the base's own limit (0.7956 on the damped default), rounded
    down: under it, and close to it, whatever the default's damping."""
    from lsmstudy.analysis.converge import load_plan
    from lsmstudy.analysis.converge.plan import limit_level
    from lsmstudy.model.scene import time_step_factor_limit

    for path in sorted((STUDIES / "accuracy").glob("*.toml")):
        plan = load_plan(path)
        limit = time_step_factor_limit(plan.base)
        top = max(r.level[0] for r in plan.runs if r.group == "time_step_factor")
        assert top == limit_level(plan.base) < limit
        assert top > 0.979 * limit
        assert limit == pytest.approx(0.7956, abs=1e-4)  # the damped default (zeta = 0.05)


def test_the_limit_is_the_one_the_clock_refuses_above():
    """time_step_factor_limit is the clock's own bound: a case just above it is refused, one
    just under it is built (the default, undamped, and with a copper flyer)."""
    import copy

    from lsmstudy.model.case import CaseError, resolve_case
    from lsmstudy.model.scene import describe, time_step_factor_limit

    base = {
        "sample": {"length": 0.2e-3, "width": 40e-6, "particle_diameter": 10e-6},
        "drive": {"kind": "flyer", "thickness": 50e-6, "velocity": 100.0},
        "outputs": {"n_probes": 1},
    }
    copper = copy.deepcopy(base)
    copper["drive"]["material"] = "copper"
    undamped = copy.deepcopy(base)
    undamped["numerics"] = {"damping_ratio": 0.0}
    limits = []
    for case in (base, copper, undamped):
        limit = time_step_factor_limit(resolve_case(case))
        limits.append(limit)
        for factor, ok in ((0.999, True), (1.001, False)):
            c = copy.deepcopy(case)
            c.setdefault("numerics", {})["time_step_factor"] = factor * limit
            if ok:
                describe(resolve_case(c), check_voids=False)
            else:
                with pytest.raises(CaseError, match="stability limit"):
                    describe(resolve_case(c), check_voids=False)
    assert limits[0] == pytest.approx(0.7956, abs=1e-4) and limits[2] > limits[0]
