"""Study files: expansion, stable ids and every bad-input error (no simulation runs here)."""

import pytest

import lsmstudy.study.spec as study_mod
from lsmstudy.study.spec import StudyError, load_study

EXAMPLE = """
[study]
name = "porosity-velocity"
[material]
preset = "alumina"
[sample]
length = 2e-3
width = 0.4e-3
particle_diameter = 10e-6
[drive]
kind = "flyer"
thickness = 0.5e-3
[voids]
diameter = 50e-6
[sweep]
"voids.porosity" = [0.0, 0.05, 0.10]
"drive.velocity" = [300.0, 500.0]
seed = { count = 3 }
"""


def study(text, name="s.toml", tmp_path=None):
    return load_study(name, text=text)


def test_the_issue_example_expands_to_the_product_in_file_order():
    s = study(EXAMPLE)
    assert len(s.cases) == 3 * 2 * 3
    assert s.output.as_posix() == "results/porosity-velocity"
    first, last = s.cases[0].swept, s.cases[-1].swept
    assert first == {"voids.porosity": 0.0, "drive.velocity": 300.0, "seed": 0}
    assert last == {"voids.porosity": 0.1, "drive.velocity": 500.0, "seed": 2}
    assert [c.swept["seed"] for c in s.cases[:4]] == [0, 1, 2, 0]  # the last varies fastest
    c = s.cases[7].case
    assert c["voids"]["porosity"] == 0.05 and c["drive"]["velocity"] == 300.0
    assert c["seed"] == 1 and c["sample"]["width"] == 0.4e-3
    assert len({x.id for x in s.cases}) == 18


def test_ranges_seed_lists_and_zips():
    text = EXAMPLE.split("[sweep]")[0] + (
        "[sweep]\n"
        '"drive.velocity" = {start = 100.0, stop = 400.0, num = 4}\n'
        "seed = [5, 9]\n"
        '[[sweep.zip]]\n"voids.porosity" = [0.05, 0.1, 0.2]\n'
        '"voids.diameter" = [30e-6, 50e-6, 80e-6]\n'
    )
    s = study(text)
    assert len(s.cases) == 4 * 2 * 3
    assert sorted({c.swept["drive.velocity"] for c in s.cases}) == [100.0, 200.0, 300.0, 400.0]
    assert {c.swept["seed"] for c in s.cases} == {5, 9}
    pairs = {(c.swept["voids.porosity"], c.swept["voids.diameter"]) for c in s.cases}
    assert pairs == {(0.05, 30e-6), (0.1, 50e-6), (0.2, 80e-6)}  # together, not a product
    assert s.swept_keys == ["drive.velocity", "seed", "voids.porosity", "voids.diameter"]
    # no sweep at all: one case
    assert len(study(EXAMPLE.split("[sweep]")[0]).cases) == 1


def test_case_ids_are_stable_and_depend_on_the_physics_alone(monkeypatch):
    a = study(EXAMPLE)
    b = study(EXAMPLE.replace('name = "porosity-velocity"', 'name = "other"\noutput = "x"'))
    assert [c.id for c in a.cases] == [c.id for c in b.cases]  # run settings do not count
    # the same physics written differently: sections reordered, a default spelled out
    reordered = EXAMPLE.replace(
        '[drive]\nkind = "flyer"\nthickness = 0.5e-3\n',
        '[drive]\nthickness = 0.5e-3\nkind = "flyer"\n',
    ).replace("[voids]\n", "[voids]\nspread = 0.0\n")
    assert [c.id for c in study(reordered).cases] == [c.id for c in a.cases]
    # changing one parameter changes the id of every case
    wider = study(EXAMPLE.replace("width = 0.4e-3", "width = 0.5e-3"))
    assert not {c.id for c in wider.cases} & {c.id for c in a.cases}
    # and so does the model version
    monkeypatch.setattr(study_mod, "MODEL_VERSION", "999")
    assert study(EXAMPLE).cases[0].id != a.cases[0].id
    # a 12-hex-digit id, as the file names use
    assert all(len(c.id) == 12 and int(c.id, 16) >= 0 for c in a.cases)


@pytest.mark.parametrize(
    "edit,match",
    [
        # an unknown key, with the nearest valid spelling
        (("[voids]\n", "[voids]\nporosty = 0.1\n"), r"s.toml: voids.porosty: unknown key "
         r"\(did you mean 'porosity'\?\)"),
        (("[study]\n", "[studdy]\n"), r"s.toml: studdy: unknown section \(did you mean 'study'"),
        (("[study]\n", "[study]\noutptu = 'x'\n"), r"study.outptu: unknown key.*'output'"),
        # a sweep key that names nothing
        (('"drive.velocity"', '"drive.velocty"'), r"sweep.drive.velocty: names nothing: "
         r".*did you mean 'drive.velocity'"),
        (("seed = { count = 3 }", '"voids.porosty" = [0.1]'), r"sweep.voids.porosty: names "
         r"nothing.*'voids.porosity'"),
        # a wrong type
        (("thickness = 0.5e-3", 'thickness = "thick"'), r"drive.thickness: .*number"),
        (("[0.0, 0.05, 0.10]", '["none", 0.1]'), r"sweep.voids.porosity: .*number"),
        # a value out of its physical range
        (("[0.0, 0.05, 0.10]", "[0.0, 0.6]"), r"sweep.voids.porosity: must be < 0.5, got 0.6"),
        (("[0.0, 0.05, 0.10]", "[-0.1]"), r"sweep.voids.porosity: must be >= 0"),
        # a unit slip: 40 m voids in a 2 mm sample
        (("diameter = 50e-6", "diameter = 40.0"), r"voids.diameter: 40 m is larger .*did you "
         r"mean 40e-6, i.e. 40 um\?"),
        # malformed sweeps
        (("seed = { count = 3 }", "seed = { count = 0 }"), r"sweep.seed: count must be a "
         r"positive"),
        (("[0.0, 0.05, 0.10]", "{start = 0.0, stop = 0.1}"),
         r"sweep.voids.porosity: a range is \{start, stop, num\}"),
        (("seed = { count = 3 }", "seed = []"), r"sweep.seed: an empty list sweeps nothing"),
        (("seed = { count = 3 }", '[[sweep.zip]]\n"drive.velocity" = [1.0, 2.0]\nseed = [1, 2]'),
         r"sweep: drive.velocity swept twice"),
    ],
)  # fmt: skip
def test_bad_input_is_an_error_naming_the_file_the_key_and_what_is_wrong(edit, match):
    old, new = edit
    assert old in EXAMPLE
    with pytest.raises(StudyError, match=match):
        study(EXAMPLE.replace(old, new, 1))


def test_a_sweep_that_names_nothing_is_an_error():
    with pytest.raises(StudyError, match=r"s.toml: sweep: names nothing"):
        study(EXAMPLE.split("[sweep]")[0] + "[sweep]\n")
    zipped = EXAMPLE.split("[sweep]")[0] + (
        '[sweep]\n[[sweep.zip]]\n"voids.porosity" = [0.1, 0.2]\n"drive.velocity" = [1.0]\n'
    )
    with pytest.raises(StudyError, match=r"sweep.zip\[0\]: the lists differ in length"):
        study(zipped)


def test_a_consistency_error_names_the_case_it_occurs_in():
    # voids of 0.39 mm do not fit in a 0.4 mm wide sample once porosity is on
    text = EXAMPLE.replace("diameter = 50e-6", "diameter = 0.39e-3")
    with pytest.raises(StudyError, match=r"voids.diameter: .*do not fit.*in the case "
                       r"voids.porosity = 0.05"):  # fmt: skip
        study(text)


def test_each_case_resolved_from_the_base_equals_resolve_case_of_the_whole_case():
    # load_study checks only the swept keys again (spec._resolve_swept): the same dicts
    import copy

    from lsmstudy.model.case import resolve_case

    text = EXAMPLE.split("[sweep]")[0] + (
        "[outputs]\nsnapshots = [1e-8, 2e-8]\n"
        "[sweep]\n"
        '"drive.velocity" = [300, 500.0]\n'  # an int, normalised to a float
        '"numerics.end_time" = ["auto", 1e-7]\n'
        '"outputs.n_probes" = [3, 5.0]\n'  # a whole float, normalised to an int
        "seed = [0, 7]\n"
        '[[sweep.zip]]\n"voids.porosity" = [0.0, 0.1]\n'
        '"voids.diameter" = [30e-6, 50e-6]\n'
    )
    s = study(text)
    assert len(s.cases) == 2 * 2 * 2 * 2 * 2
    for c in s.cases:
        whole = copy.deepcopy(s.base)
        for k, v in c.swept.items():
            section, _, name = k.partition(".")
            if name:
                whole.setdefault(section, {})[name] = v
            else:
                whole[k] = v
        want = resolve_case(whole)
        assert c.case == want
        assert list(c.case) == list(want)  # the same order, section by section
        assert all(list(c.case[k]) == list(want[k]) for k in want if isinstance(want[k], dict))
        assert type(c.case["drive"]["velocity"]) is float
        assert type(c.case["outputs"]["n_probes"]) is int
    # no list shared between two cases or with the base
    a, b = s.cases[0].case["outputs"]["snapshots"], s.cases[1].case["outputs"]["snapshots"]
    assert a == b and a is not b


# load_study's fast path (planning 10,000 cases, benchmarks/README.md): every key type swept,
# neutral keys at their default and not, a zip across two sections, a list in the base
MANY = EXAMPLE.split("[sweep]")[0] + (
    "[outputs]\nsnapshots = [1e-8, 2e-8]\n"
    "[sweep]\n"
    '"drive.velocity" = [300.0, 500]\n'
    '"drive.material" = ["target", "steel"]\n'  # neutral: left out of the id at its default
    '"numerics.rotation" = [true, "auto"]\n'
    '"numerics.end_time" = ["auto", 1e-7]\n'
    '"numerics.strip" = ["auto", "off"]\n'  # neutral
    '"outputs.n_probes" = [3, 5.0]\n'
    '"sample.rear" = ["free", "trap"]\n'
    "seed = [0, 7]\n"
    '[[sweep.zip]]\n"voids.porosity" = [0.0, 0.1]\n"grains.size" = [0.0, 40e-6]\n'
)


def whole_case(s, c):
    """The study's scene with a case's swept values set: what resolve_case resolves."""
    import copy

    whole = copy.deepcopy(s.base)
    for k, v in c.swept.items():
        section, _, name = k.partition(".")
        if name:
            whole.setdefault(section, {})[name] = v
        else:
            whole[k] = v
    return whole


def test_the_ids_of_a_sweep_are_case_id_of_each_whole_case(monkeypatch):
    from lsmstudy.model.case import resolve_case

    s = study(MANY)
    assert len(s.cases) == 2**9
    want = [study_mod.case_id(resolve_case(whole_case(s, c))) for c in s.cases]
    assert [c.id for c in s.cases] == want

    # made by the fast path (spec._Ids), not by case_id: the same with case_id refused
    def refused(resolved):
        raise AssertionError("case_id called")

    monkeypatch.setattr(study_mod, "case_id", refused)
    assert [c.id for c in study(MANY).cases] == want
    # an id stands for its case alone: the neutral keys' default is left out, not the others
    assert len(set(want)) == len(want)


def firsts(keys) -> list[int]:
    """For each item, the index of the first item of the same key: the grouping, as a list."""
    seen = {}
    return [seen.setdefault(k, i) for i, k in enumerate(keys)]


@pytest.mark.parametrize(
    "sweep,n_points",
    [
        (None, 2**8),  # MANY: 2 seeds a point
        # a seed zipped with the diameter (seeds 1 and 2 of one point), 0.0 and -0.0 (equal
        # numbers, two cases: their JSON differs)
        (
            '[sweep]\n"voids.porosity" = [0.0, -0.0, 0.1]\n'
            '[[sweep.zip]]\nseed = [1, 2, 3]\n"voids.diameter" = [30e-6, 30e-6, 40e-6]\n',
            6,
        ),
        (
            '[sweep]\n"material.density" = [3900.0, 4000]\n'
            '"sample.particle_diameter" = [10e-6, 20e-6]\nseed = {count = 2}\n',
            4,
        ),
        ("[sweep]\nseed = {count = 3}\n", 1),
    ],
)
def test_points_and_flyers_group_the_cases_as_their_whole_json(sweep, n_points):
    # describe_cases and flyer_notes key each case by Study.point_key / flyer_key, made from
    # the swept values: the same grouping as the JSON of the whole case (cost's keys)
    from lsmstudy.study import cost

    s = study(MANY if sweep is None else EXAMPLE.split("[sweep]")[0] + sweep)
    assert s.from_sweep and all(c.point is not None for c in s.cases)
    assert firsts(s.point_key(c) for c in s.cases) == firsts(cost.point_key(c) for c in s.cases)
    assert firsts(s.flyer_key(c) for c in s.cases) == firsts(cost.flyer_key(c) for c in s.cases)
    assert len({s.point_key(c) for c in s.cases}) == n_points


def test_the_consistency_check_reads_no_seed():
    # load_study checks a swept point's first case as a whole and not its other seeds
    # (spec._resolve_swept's ``consistent``): that holds while the check reads no seed
    from lsmstudy.model.case import _check_consistency, resolve_case

    class NoSeed(dict):
        def __getitem__(self, key):
            assert key != "seed", "the consistency check reads the seed"
            return super().__getitem__(key)

        def get(self, key, default=None):
            assert key != "seed", "the consistency check reads the seed"
            return super().get(key, default)

    s = study(MANY)
    for c in s.cases[:: 2**4]:
        _check_consistency(NoSeed(c.case))
    piston = resolve_case({"drive": {"kind": "piston"}, "fracture": {"criterion": "strain"}})
    _check_consistency(NoSeed(piston))


PLAN = """
[study]
name = "plan-small"
[sample]
length = 200e-6
width = 100e-6
particle_diameter = 10e-6
[drive]
kind = "flyer"
thickness = 20e-6
[voids]
diameter = 20e-6
[sweep]
"voids.porosity" = { start = 0.0, stop = 0.3, num = 4 }
"drive.material" = ["target", "copper"]
seed = { count = 3 }
[outputs]
n_probes = 3
"""


@pytest.mark.parametrize("args", [[], ["--all"]])
def test_plan_prints_what_the_paths_before_the_fast_ones_printed(tmp_path, monkeypatch, args):
    # the plan of benchmarks/plan-10k.toml's kind, with load_study's, describe_cases',
    # flyer_notes' and the voids' fast paths, then with the paths they replace: the same text
    import numpy as np
    from typer.testing import CliRunner

    from lsmstudy.cli import app
    from lsmstudy.model import scene
    from lsmstudy.model.microstructure import place_voids
    from lsmstudy.study import cost

    path = tmp_path / "plan.toml"
    path.write_text(PLAN)

    def plan():
        out = CliRunner().invoke(app, ["plan", str(path), *args])
        assert out.exit_code == 0, out.output
        return out.stdout, out.stderr

    fast = plan()
    assert "24 cases" in fast[0] and "note: flyer copper" in fast[1]

    resolve = study_mod._resolve_swept

    class Ids:  # case_id of the whole resolved case
        def __init__(self, base, factors):
            pass

        def __call__(self, resolved, combo):
            return study_mod.case_id(resolved)

    def removed_sites(*args):
        return int(np.count_nonzero(place_voids(*args).removed))

    monkeypatch.setattr(study_mod, "_Ids", Ids)
    monkeypatch.setattr(study_mod, "_resolve_swept", lambda base, swept, nested, **_: resolve(
        base, swept))  # fmt: skip
    monkeypatch.setattr(study_mod.Study, "point_key", lambda self, c: cost.point_key(c))
    monkeypatch.setattr(study_mod.Study, "flyer_key", lambda self, c: cost.flyer_key(c))
    monkeypatch.setattr(scene, "removed_sites", removed_sites)
    monkeypatch.setattr(cost, "case_costs", lambda sizes: {
        cid: cost.case_cost(sz) for cid, sz in sizes.items()})  # fmt: skip
    assert plan() == fast
