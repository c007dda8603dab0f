"""The front door: what every command reads first of a file, checked in one place.

Every kind of file a command takes (a study file, an explore file, a convergence file, a
material file) names its results in a ``[study]`` section: ``name`` (default: the file's
stem) and ``output`` (default: ``results/<name>`` beside the file). ``read_file`` reads the
text and the TOML, ``read_header`` the section; both raise :class:`StudyError`, which names
the file and the key, so every command refuses a bad file with the same words and exit code.

The rules, and why (issue 36's trial on a fresh clone):

- a name is one plain folder name of at most ``MAX_NAME_BYTES`` bytes: no path separator, no
  ``.`` or ``..``, no control character, no leading or trailing space. So the default results
  folder stays inside the study file's folder tree; only an explicit ``output`` leaves it;
- the results folder is never the study file's own folder, nor a folder that holds it: the
  tool writes ``study.toml``, ``study.nc``, ``report.md`` and ``cases/`` there and ``prune``
  deletes in it (``output = "."`` overwrote a user's own ``study.toml`` and ``report.md``);
- an existing results folder is either empty or one of lsmstudy's (it holds one of
  ``RESULTS_MARKS``): a folder of the user's own files is refused, not written into;
- the copy of a study file that ``run`` keeps in its results folder (``<output>/study.toml``
  beside ``.study.json``) is refused: run the study file itself (the copy recomputed every
  case into ``results/x/results/x``).
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

STUDY_KEYS = {"name": "study name (default: the file's stem)", "output": "results folder"}
#: a name is a folder name: at most this many bytes (UTF-8), leaving room under the file
#: system's 255 for the names made from it
MAX_NAME_BYTES = 100
#: the owner record of a results folder (``provenance.record_owner``)
STUDY_RECORD = ".study.json"
#: entries that only lsmstudy makes in a results folder: one of them marks the folder as one
RESULTS_MARKS = (STUDY_RECORD, ".lock", "study.nc", "cases")


class StudyError(ValueError):
    """Bad study input: names the file, the key and what is wrong."""

    def __init__(self, path: str | Path, key: str, message: str):
        self.path, self.key, self.message = str(path), key, message
        where = f"{key}: " if key else ""
        super().__init__(f"{path}: {where}{message}")


def read_text(path: Path) -> str:
    """A study file's text; StudyError for a missing file, a folder or an unreadable one."""
    path = Path(path)
    try:
        # utf-8-sig: a file saved with a byte-order mark (some Windows editors) reads as text
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise StudyError(path, "", "no such file") from None
    except IsADirectoryError:
        raise StudyError(path, "", "is a folder; give the study file (TOML) itself") from None
    except PermissionError:
        raise StudyError(path, "", "cannot be read (permission denied)") from None
    except UnicodeDecodeError:
        raise StudyError(path, "", "is not a text (TOML) file") from None
    except OSError as exc:
        raise StudyError(path, "", f"cannot be read: {exc.strerror or exc}") from None


def parse_toml(path: Path, text: str) -> dict:
    """The TOML of a file's text; StudyError where it is not TOML, or says nothing at all."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(path, "", f"not valid TOML: {exc}") from None
    if not data:
        raise StudyError(
            path, "", "is empty: a study file names at least its [sample] or [drive] (see "
            "docs/study-file.md); every key left out takes its default"
        )  # fmt: skip
    return data


def read_file(path: str | Path, text: str | None = None) -> tuple[Path, str, dict]:
    """(path, text, TOML) of a file any command takes, checked for what every kind shares:
    readable, TOML, not empty, not the copy a run keeps in its results folder."""
    path = Path(path)
    _check_not_copy(path)
    if text is None:
        text = read_text(path)
    return path, text, parse_toml(path, text)


def _check_not_copy(path: Path) -> None:
    if path.name == "study.toml" and (path.parent / STUDY_RECORD).exists():
        raise StudyError(
            path,
            "",
            "is the copy of a study file that lsmstudy keeps in its results folder; give the "
            "study file itself (its path is in .study.json beside this copy)",
        )


def control_character(text: str) -> str:
    """What is wrong with a name's characters: a control character (NUL, newline...) or ""."""
    for ch in text:
        if ord(ch) < 32 or ord(ch) == 127:
            return f"a control character ({ch!r})"
    return ""


def check_name(path, name) -> None:
    """A study's name names its folder (results/<name>): one plain folder name, never a path."""
    if not isinstance(name, str):
        raise StudyError(path, "study.name", f"expected a name (a string), got {name!r}")
    if not name.strip():
        raise StudyError(path, "study.name", f"expected a non-blank name, got {name!r}")
    bad = control_character(name)
    if bad:
        raise StudyError(path, "study.name", f"{bad} in the name {name!r}")
    if "/" in name or "\\" in name:
        raise StudyError(
            path,
            "study.name",
            f"{name!r} holds a path separator; a name is one folder name (set [study] output "
            "for another folder)",
        )
    if name.strip() in (".", ".."):
        raise StudyError(
            path, "study.name", f"{name!r} would put the results outside results/; give a name"
        )
    if name != name.strip():
        raise StudyError(path, "study.name", f"{name!r} begins or ends with a space")
    size = len(name.encode("utf-8"))
    if size > MAX_NAME_BYTES:
        raise StudyError(
            path,
            "study.name",
            f"is {size} bytes long; a name is a folder name of at most {MAX_NAME_BYTES} bytes",
        )


def read_header(path: Path, data: dict) -> tuple[str, Path]:
    """(name, results folder) of a file's ``[study]`` section, which is taken out of ``data``;
    the results folder is relative to the file's folder, not to where the command runs."""
    meta = data.pop("study", {}) or {}
    if not isinstance(meta, dict):
        raise StudyError(path, "study", "expected a table")
    for key in meta:
        if key not in STUDY_KEYS:
            from lsmstudy.model.case import nearest

            raise StudyError(path, f"study.{key}", f"unknown key{nearest(key, STUDY_KEYS)}")
    name = meta.get("name", path.stem)
    check_name(path, name)
    output = meta.get("output", str(Path("results") / name))
    if not isinstance(output, str) or not output.strip():
        raise StudyError(path, "study.output", f"expected a folder name, got {output!r}")
    bad = control_character(output)
    if bad:
        raise StudyError(path, "study.output", f"{bad} in the folder name {output!r}")
    try:
        expanded = Path(output).expanduser()
    except RuntimeError as exc:  # ~user of no such user
        raise StudyError(path, "study.output", f"{output!r}: {exc}") from None
    long = [part for part in expanded.parts if len(part.encode("utf-8")) > 255]
    if long:
        raise StudyError(
            path,
            "study.output",
            f"a folder name of {len(long[0].encode('utf-8'))} bytes; a file system takes 255",
        )
    folder = tidy(path.parent / expanded)
    check_results_folder(path, folder, "study.output" if "output" in meta else "study.name")
    return name, folder


def tidy(folder: Path) -> Path:
    """``studies/paper/../../results/x`` as ``results/x``, where that is the same folder (a
    symbolic link before a ``..`` would make it another: then as given)."""
    norm = Path(os.path.normpath(folder))
    try:
        return norm if norm.resolve() == folder.resolve() else folder
    except OSError:
        return folder


def check_results_folder(path: Path, folder: Path, key: str = "study.output") -> None:
    """Refuse a results folder that would meet the user's own files (see the module)."""
    here = Path(os.path.abspath(path.parent))
    there = Path(os.path.abspath(folder))
    try:
        resolved_here, resolved_there = here.resolve(), there.resolve()
    except OSError:
        resolved_here, resolved_there = here, there
    for a, b in ((here, there), (resolved_here, resolved_there)):
        if a == b or b in a.parents:
            raise StudyError(
                path,
                key,
                f"the results folder {folder} is the study file's own folder, or holds it: "
                "lsmstudy writes study.toml, study.nc, report.md and cases/ there, and prune "
                "deletes in it; give the results a folder of their own (the default is "
                "results/<name>)",
            )
    try:
        entries = os.listdir(folder)
    except OSError:  # not there yet (or not a folder: the run says so when it writes)
        return
    if entries and not any(m in entries for m in RESULTS_MARKS):
        shown = ", ".join(sorted(entries)[:3]) + (", ..." if len(entries) > 3 else "")
        raise StudyError(
            path,
            key,
            f"the results folder {folder} holds files that lsmstudy did not make ({shown}); "
            "lsmstudy writes only into an empty folder or one of its own: give another output",
        )


def foreign_message(file: Path, output: Path, rec: dict | None, how: str = "") -> str:
    """The one refusal of a results folder that another study file owns (exit 5)."""
    owner = (rec or {}).get("study_file")
    return (
        f"{file}: {output} holds the results of another study file ({owner}); give this file "
        f"its own [study] name or output{how}"
    )
