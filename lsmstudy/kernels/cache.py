"""Where the numba kernels' on-disk cache lives, found without importing numba.

The folder is named by a hash of the kernels' source and the numba version (see
``lsmstudy.kernels``). Its warm markers are ``kernels.warm``'s: their name depends on the
locator that ``kernels.jit`` installs, and so imports numba; this module imports neither.
"""

from __future__ import annotations

import hashlib
import os
from importlib.metadata import version
from pathlib import Path

KERNELS = Path(__file__).parent


def cache_dir() -> Path:
    digest = hashlib.sha256(version("numba").encode())
    for path in sorted(KERNELS.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "lsmstudy" / "numba" / digest.hexdigest()[:16]


def enabled() -> bool:
    return os.environ.get("LSMSTUDY_NUMBA_CACHE", "1") != "0"
