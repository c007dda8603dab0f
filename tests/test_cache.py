"""The kernel cache a user can see and clear, and a freshly filled folder checked before it is
trusted (issue 34 item 5): a folder whose kernels crash a fresh process is set aside and
compiled again."""

import sys

from typer.testing import CliRunner

from lsmstudy.cli import app
from lsmstudy.kernels.cache import cache_dir
from lsmstudy.run import cache_check

CRASH = "import os; os.abort()"  # SIGABRT, as a corrupted heap ends a process


def crash_until(marker):
    """A check process that crashes until ``marker`` exists (the folder compiled again)."""

    def command(variants):
        code = f"import os, pathlib\nif not pathlib.Path({str(marker)!r}).exists():\n    os.abort()"
        return [sys.executable, "-c", code]

    return command


def test_a_folder_that_passes_is_left_alone(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    folder = cache_dir()
    folder.mkdir(parents=True)
    (folder / "k.nbc").write_text("x")
    said = []
    ok = cache_check.check_new_folder(
        [(True, True)], said.append, lambda v: [sys.executable, "-c", "pass"]
    )
    assert ok and said == [] and (folder / "k.nbc").exists()


def test_a_folder_that_crashes_a_fresh_process_is_set_aside_and_compiled_again(
    tmp_path, monkeypatch
):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    folder = cache_dir()
    folder.mkdir(parents=True)
    (folder / "k.nbc").write_text("poisoned")
    marker = tmp_path / "compiled-again"
    calls = []

    def command(variants):
        calls.append(list(variants))
        if len(calls) == 2:  # the compile in a new folder: it fills it (here: the marker)
            folder.mkdir(parents=True, exist_ok=True)
            marker.touch()
        return crash_until(marker)(variants)

    (folder / ".warm-r1d0").touch()  # a variant compiled before: checked with the new ones
    said = []
    ok = cache_check.check_new_folder([(True, True), (False, False)], said.append, command)
    assert ok and len(calls) == 3
    assert calls[0] == [(False, False), (True, False), (True, True)]
    aside = [p for p in folder.parent.iterdir() if ".poisoned-" in p.name]
    assert len(aside) == 1 and (aside[0] / "k.nbc").read_text() == "poisoned"
    assert folder.is_dir() and not (folder / "k.nbc").exists()
    assert len(said) == 1 and "failed its check" in said[0] and "signal 6" in said[0]
    assert aside[0].name in said[0]


def test_a_folder_that_fails_again_is_said_and_the_run_goes_on(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    cache_dir().mkdir(parents=True)
    said = []
    ok = cache_check.check_new_folder(
        [(True, True)], said.append, lambda v: [sys.executable, "-c", CRASH]
    )
    assert not ok and len(said) == 2 and "failed its check too" in said[1]
    assert "lsmstudy cache --clear" in said[1]


def test_the_check_is_off_where_asked_or_where_nothing_is_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    crash = lambda v: [sys.executable, "-c", CRASH]  # noqa: E731
    for env, value in (("LSMSTUDY_CACHE_CHECK", "0"), ("LSMSTUDY_NUMBA_CACHE", "0")):
        monkeypatch.setenv(env, value)
        assert cache_check.check_new_folder([(True, True)], print, crash)
        monkeypatch.delenv(env)
    assert not cache_check.check_new_folder([(True, True)], lambda s: None, crash)


def test_lsmstudy_cache_shows_the_folder_and_its_variants_and_clears_them(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    folder = cache_dir()
    runner = CliRunner()
    res = runner.invoke(app, ["cache"])
    assert res.exit_code == 0 and str(folder) in res.output and "empty" in res.output
    folder.mkdir(parents=True)
    (folder / "a.nbc").write_bytes(b"\0" * 2**20)
    (folder / ".warm-r1d1").touch()
    (folder / ".warm-r0d0").touch()
    old = folder.with_name("0123456789abcdef")
    old.mkdir()
    poisoned = folder.with_name(f"{folder.name}.poisoned-1")
    poisoned.mkdir()
    res = runner.invoke(app, ["cache"])
    assert res.exit_code == 0, res.output
    assert "1.0 MiB, 1 compiled entries" in res.output
    assert "variants compiled: no rotation, undamped; rotation, damped" in res.output
    assert "another version's: 0123456789abcdef" in res.output
    assert f"set aside as poisoned: {poisoned.name}" in res.output
    res = runner.invoke(app, ["cache", "--clear"])
    assert res.exit_code == 0 and "deleted 3 folder(s)" in res.output, res.output
    assert list(folder.parent.iterdir()) == []


def test_the_client_says_where_the_cache_is_off_and_compiles_only_what_is_not_warm(
    tmp_path, monkeypatch
):
    """runner._compile_first: with the cache off, a message and no compile (a compile in the
    client would serve no worker); with it on, the variants not yet warm, compiled once."""
    from types import SimpleNamespace

    from lsmstudy.model.case import resolve_case
    from lsmstudy.run import simulate
    from lsmstudy.study import runner

    compiled = []
    monkeypatch.setattr(simulate, "warm_up", lambda v: compiled.append(list(v)) or 1.0)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    todo = [SimpleNamespace(case=resolve_case({})), SimpleNamespace(case=resolve_case({}))]
    said = []
    monkeypatch.setenv("LSMSTUDY_NUMBA_CACHE", "0")
    runner._compile_first(todo, said.append)
    assert compiled == [] and len(said) == 1
    assert said[0].startswith("LSMSTUDY_NUMBA_CACHE=0: every worker process compiles")
    monkeypatch.delenv("LSMSTUDY_NUMBA_CACHE")
    said.clear()
    runner._compile_first(todo, said.append)
    assert compiled == [[(True, True)]] and "compiling the numba kernels" in said[0]
    from lsmstudy.kernels.warm import mark_warm

    mark_warm((True, True))
    said.clear()
    runner._compile_first(todo, said.append)
    assert compiled == [[(True, True)]] and said == []  # warm: the workers only load


def test_a_users_numba_cache_dir_is_not_lsmstudys_to_show_check_or_clear(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "theirs"))
    (tmp_path / "theirs").mkdir()
    (tmp_path / "theirs" / "k.nbc").write_text("x")
    runner = CliRunner()
    res = runner.invoke(app, ["cache"])
    assert res.exit_code == 0 and "numba's own layout" in res.output
    res = runner.invoke(app, ["cache", "--clear"])
    assert res.exit_code == 2 and "delete it yourself" in res.output
    assert (tmp_path / "theirs" / "k.nbc").exists()
    crash = lambda v: [sys.executable, "-c", CRASH]  # noqa: E731
    assert cache_check.check_new_folder([(True, True)], print, crash)  # not checked, not moved
    assert (tmp_path / "theirs" / "k.nbc").exists()
