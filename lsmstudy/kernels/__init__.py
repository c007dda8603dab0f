"""Numba kernels. This package imports nothing from the rest of lsmstudy.

The jit flags live here, in one place. ``fastmath`` stays off: the tests demand bit-for-bit
determinism and round-off-level invariants, and reassociation would cost both.
The on-disk cache is on, warmed by the parent process before any fan-out (see
``lsmstudy.simulate.warm_up``), because compiling costs seconds per process.
"""

import os

JIT = {
    "nogil": True,
    "fastmath": False,
    "error_model": "numpy",
    "boundscheck": False,
    "cache": os.environ.get("LSMSTUDY_NUMBA_CACHE", "1") != "0",
}
