"""Where the numba kernels' on-disk cache lives, found without importing numba (the warm
marker's name imports ``kernels.jit``, and numba with it).

The folder is named by a hash of the kernels' source and the numba version (see
``lsmstudy.kernels``). A ``.warm-r<rotation>d<damping>`` file in it (``.warm-<checkout>-r..``
where numba's own layout is in use, see ``_marker``) says that a warm-up compiled every kernel
of that variant into it (``run.simulate.warm_up``), so that a study's client can skip its own
warm-up (1 to 2 s) when workers will only load.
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


def _marker() -> str:
    """The warm marker. With the kernels filed by content (``kernels.jit._shared_locator``),
    one for every checkout of this source; where numba's own layout is in use (it files each
    kernel under its source file's path, so a second checkout of the same source compiles
    again into the same folder), one per checkout, so that a marker left by the first does not
    tell a second checkout's client to skip compiling."""
    from lsmstudy.kernels import jit

    if jit.SHARED:
        return ".warm"
    return ".warm-" + hashlib.sha256(str(KERNELS.resolve()).encode()).hexdigest()[:12]


def _variant_marker(variant) -> str:
    rotation, damping = variant
    return f"{_marker()}-r{int(bool(rotation))}d{int(bool(damping))}"


def is_warm(variants=((True, True),)) -> bool:
    """A warm-up compiled the kernels of every one of these (rotation, damping) variants."""
    return enabled() and all((cache_dir() / _variant_marker(v)).exists() for v in variants)


def mark_warm(variant=(True, True)) -> None:
    if enabled():
        d = cache_dir()
        d.mkdir(parents=True, exist_ok=True)
        (d / _variant_marker(variant)).touch()
