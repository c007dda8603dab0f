"""Numba kernels. This package imports nothing from the rest of lsmstudy but its cache path.

The jit flags live in ``kernels.jit``, in one place; this file imports nothing, so that the
light modules (``kernels.state``: the bundles and the energy ledger) load without numba.
"""
