"""lsmstudy: parameter studies of shock fracture in porous ceramics (2D lattice-spring model).

Heavy modules (numba, xarray, dask) load only when used, so the CLI starts fast.
"""

__version__ = "0.1.0"
# part of every case id: raised when the same resolved case gives other results or outputs
# ("2": issue 22's auto output interval, floored at d / c_L and sparse while a run settles)
MODEL_VERSION = "2"

__all__ = ["simulate", "open_study", "open_dataset", "__version__", "MODEL_VERSION"]


def simulate(case, threads=None, progress=None):
    """Run one case (a nested mapping; see README) and return an xarray Dataset."""
    from lsmstudy.run.simulate import simulate as _simulate

    return _simulate(case, threads=threads, progress=progress)


def open_study(path, grid=True):
    """A study's results (study file or study.nc) as an N-D grid over its swept parameters."""
    from lsmstudy.study.reader import open_study as _open

    return _open(path, grid=grid)


def open_dataset(path):
    """One file lsmstudy wrote (a case file or study.nc) as an xarray Dataset."""
    from lsmstudy.run.dataset import open_dataset as _open

    return _open(path)
