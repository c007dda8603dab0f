"""Results computed before the layout of issue 21 are still found complete after it.

tests/data/pre-layout/ holds a two-case study run by lsmstudy at commit cdded2e, the last
commit of the flat package (its case files, study.nc and the folder's owner record). The case
ids come from the resolved case alone, so the move must leave them, and so every cached
result, as they were. (The study file states ``damping_ratio = 0.0``, the default of then: the
default has been 0.05 since issue 18, and a case that leaves the key out is another case now.)

Since issue 22 the model version is "2" (the auto output interval moved: these cases, of an
explicit 4 ns end, sample every 10 steps now, not every step), so the same study is no longer
complete: the ids of model version 1 are checked in-process, and ``status`` shows the stored
results as what they are now, another version's, not served.
"""

import shutil
import subprocess
import sys
from pathlib import Path

DATA = Path(__file__).parent / "data" / "pre-layout"


def test_a_study_run_before_the_move_is_found_complete(tmp_path, monkeypatch):
    from lsmstudy.study import spec
    from lsmstudy.study.provenance import case_states
    from lsmstudy.study.spec import load_study

    shutil.copytree(DATA, tmp_path / "pre-layout")
    study_file = tmp_path / "pre-layout" / "tiny.toml"
    stored = sorted(p.stem for p in (tmp_path / "pre-layout" / "results" / "cases").glob("*.nc"))
    assert stored == ["d1f91cb63b60", "d622fdc1b5a5"]
    with monkeypatch.context() as m:
        m.setattr(spec, "MODEL_VERSION", "1")  # the version the results were made with
        study = load_study(study_file)
        assert sorted(c.id for c in study.cases) == stored
        assert set(case_states(study).values()) == {"done"}
    # model version 2: the same cases have other ids, and the old results are not served
    study = load_study(study_file)
    assert not {c.id for c in study.cases} & set(stored)
    out = subprocess.run(
        [str(Path(sys.executable).parent / "lsmstudy"), "status", str(study_file)],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 1, out.stderr
    assert "0 done" in out.stdout and "2 missing" in out.stdout, out.stdout
