"""The command line, thin: each command parses, calls the library and prints (``lsmstudy``,
``python -m lsmstudy`` and ``python -m lsmstudy.cli``).

- ``common``: the app, the exit codes, the shared options, the messages and the estimate's
  limits;
- ``study_commands``: plan, run, status, report, show, prune;
- ``tool_commands``: case, converge, calibrate, explore, cache.

Nothing heavy (numba, xarray, dask, matplotlib) is imported at start, so ``--help`` is fast.
"""

from lsmstudy.cli import study_commands, tool_commands  # noqa: F401 (they add the commands)
from lsmstudy.cli.common import _load, _sizes, app, main  # noqa: F401 (the entry points)

__all__ = ["app", "main"]
