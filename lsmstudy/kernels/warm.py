"""The warm markers of the kernel cache: a ``.warm-r<rotation>d<damping>`` file in the cache
folder (``.warm-<checkout>-r..`` where numba's own layout is in use, see ``_marker``) says that
a warm-up compiled every kernel of that variant into it (``run.simulate.warm_up``), so that a
study's client can skip its own warm-up (1 to 2 s) when workers will only load.

Apart from ``kernels.cache`` (the folder, found without numba) since the marker's name depends
on ``kernels.jit``'s locator: cache <- jit <- warm, no circle (issue 36).
"""

from __future__ import annotations

import hashlib

from lsmstudy.kernels import jit
from lsmstudy.kernels.cache import KERNELS, cache_dir, enabled


def _marker() -> str:
    """The warm marker. With the kernels filed by content (``kernels.jit._shared_locator``),
    one for every checkout of this source; where numba's own layout is in use (it files each
    kernel under its source file's path, so a second checkout of the same source compiles
    again into the same folder), one per checkout, so that a marker left by the first does not
    tell a second checkout's client to skip compiling."""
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
