"""A kernel cache folder that a warm-up has just filled is checked before it is trusted.

Numba's on-disk cache can be left so that a later load of its kernels crashes (a segfault, a
corrupted heap: three such folders were found here, see ``kernels.jit``), and a process that
compiled the kernels itself never loads them, so it cannot tell. So after a warm-up that
compiled a variant into a folder (its warm marker was absent), a fresh process loads every
kernel of every variant the folder holds, together, and runs their tiny cases (``warm_up``
again, which then only loads). A folder whose check fails is set aside as
``<folder>.poisoned-<time>`` with a message; the kernels are compiled again into a new folder
by another process, and that one is checked in turn. ``LSMSTUDY_CACHE_CHECK=0`` turns the
check off (the checking process runs with it off). The check catches a crash, not a wrong
number: the symbol names that made two variants' kernels meet are now unique to their process
(``kernels.jit._install_unique_symbols``), which is the fix; this is the second line.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

ENV = "LSMSTUDY_CACHE_CHECK"
#: seconds a check (a load of every kernel of the variants, and a tiny case) may take
CHECK_TIMEOUT = 1800.0


def enabled() -> bool:
    """The cache is on and lsmstudy's (no NUMBA_CACHE_DIR), compiled (not NUMBA_DISABLE_JIT),
    and the check not turned off."""
    from lsmstudy.kernels.cache import enabled as cache_enabled

    jit_off = os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0")
    # a user's NUMBA_CACHE_DIR is numba's own folder, not lsmstudy's: not checked, not moved
    theirs = bool(os.environ.get("NUMBA_CACHE_DIR"))
    return cache_enabled() and not jit_off and not theirs and os.environ.get(ENV, "1") != "0"


def warm_up_command(variants: Sequence[tuple[bool, bool]]) -> list[str]:
    """A fresh process that warms these variants up (loading what the folder holds)."""
    pairs = [(bool(r), bool(d)) for r, d in variants]
    code = f"from lsmstudy.run.simulate import warm_up; warm_up({pairs!r})"
    return [sys.executable, "-c", code]


def _run(command: list[str]) -> tuple[bool, str]:
    """(the process ended well, why not): a crash is a negative return code (the signal)."""
    env = {**os.environ, ENV: "0"}
    try:
        res = subprocess.run(
            command, env=env, capture_output=True, text=True, timeout=CHECK_TIMEOUT, check=False
        )
    except subprocess.TimeoutExpired:
        return False, f"did not finish in {CHECK_TIMEOUT:.0f} s"
    if res.returncode == 0:
        return True, ""
    if res.returncode < 0:
        why = f"killed by signal {-res.returncode}"
    else:
        why = f"exit code {res.returncode}"
    tail = (res.stderr or "").strip().splitlines()[-1:] or [""]
    return False, f"{why}{': ' + tail[0] if tail[0] else ''}"


def set_aside(folder: Path) -> Path:
    """Move a folder out of the cache's way: ``<folder>.poisoned-<unix time>``."""
    target = folder.with_name(f"{folder.name}.poisoned-{int(time.time())}")
    n = 1
    while target.exists():
        target = folder.with_name(f"{folder.name}.poisoned-{int(time.time())}-{n}")
        n += 1
    folder.rename(target)
    return target


def warm_variants() -> list[tuple[bool, bool]]:
    """The (rotation, damping) variants whose warm marker the cache folder holds."""
    from lsmstudy.kernels.warm import is_warm

    pairs = [(r, d) for r in (True, False) for d in (True, False)]
    return [v for v in pairs if is_warm((v,))]


def check_new_folder(
    variants: Sequence[tuple[bool, bool]],
    echo: Callable[[str], None] | None = None,
    command: Callable[[Sequence[tuple[bool, bool]]], list[str]] = warm_up_command,
) -> bool:
    """Check the cache folder that a warm-up of ``variants`` has just filled (see the module);
    True where it (or the folder compiled again in its place) passed. ``command``: the process
    that loads and runs the variants (the warm-up; a test gives one that crashes)."""
    if not enabled():
        return True
    from lsmstudy.kernels.cache import cache_dir

    echo = echo or (lambda line: print(line, file=sys.stderr, flush=True))
    folder = cache_dir()
    # with every variant the folder holds, in one process: two variants compiled by two
    # processes could each load alone and crash together (kernels.jit._install_unique_symbols)
    variants = sorted({*map(tuple, variants), *warm_variants()})
    ok, why = _run(command(variants))
    if ok:
        return True
    aside = set_aside(folder) if folder.exists() else folder
    echo(
        f"warning: the kernel cache {folder} failed its check (a fresh process loading its "
        f"kernels: {why}); set aside as {aside.name}, compiling again (a few minutes)"
    )
    _run(command(variants))  # compiles into a new folder of the same name
    ok, why = _run(command(variants))
    if not ok:
        echo(
            f"warning: the kernel cache compiled again failed its check too ({why}); this run "
            f"goes on with its own kernels. If a later run crashes, run 'lsmstudy cache --clear' "
            f"or set LSMSTUDY_NUMBA_CACHE=0"
        )
    return ok
