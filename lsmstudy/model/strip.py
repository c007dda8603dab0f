"""The narrowest periodic strip (issue 22, item 6): a scene with nothing random across its width
runs on a few columns, and its outputs are reported for the width asked for.

Why it is the same answer. The lattice is periodic in y with the period ``n_cols d``. Where
nothing in the scene depends on y (no voids, no grains, no Weibull disorder: every target
particle is the same, the drive and the rear face act on whole rows), the initial state is
invariant under a shift of one column, and so is every later state: each column of the full
width moves as every other, and a strip of ``m`` columns (any ``m`` the lattice allows) holds the
same columns. Floating point can break the symmetry only where a bond's breaking test falls
within round-off of its limit; ``run.strip.check_strip`` looks at the strip's end state and refuses
to report it for the full width where the columns did not all break alike (the run is then
done again at the full width, ``used.numerics.strip_note`` says why).

The narrowest strip. ``MIN_COLUMNS`` = 3: a periodic row of two sites would bond each particle
twice to one neighbour (``lattice.triangular_lattice`` refuses it). The other constraints the
kernels set do not bind: the bond kernel's chunks are whole rows (``lattice.row_chunks``:
independent of the width); the contact search puts a strip narrower than three cells in one
cell across and finds its pairs by the minimum image, which is exact while the period is more
than twice the contact range d (3 d is). The strip's columns divide the full width's, so that
the full width is whole copies of it: per-particle maps are the strip's tiled, counts the
strip's times the copies (``run.strip.expand``).

What is reported (every output variable of ``run.dataset.VARIABLES`` is in one of the sets
below, in ``run.strip``; a variable in none of them makes ``expand`` fail, so a new output
must be placed):

- ``KEEP``: intensive (means, fractions, depths, times, speeds, profiles, the free-surface
  record): the strip's value is the full width's.
- ``SCALE``: extensive per unit thickness across the width (particles, bonds, energies in J/m,
  the trap's energy and momentum): the strip's times the copies.
- ``TILE_PARTICLE``, ``TILE_BOND``: per target particle, per broken bond: the strip's, in the
  full width's order (row-major over the full grid; broken bonds by direction, then particle).
- ``RUN``: what measures the run itself (wall and loop time, its throughput, the contact list's
  rebuilds): the strip's, as run.

One exception to the symmetry argument lies in the end-state diagnostics, not in the physics:
a piece of the target is *substantial* when it holds ``SUBSTANTIAL_ROWS * n_cols`` particles,
a threshold that grows with the width. A piece that wraps the width (one that holds whole rows)
grows with it too, but a piece with one particle per row (a column of fragments joined only by
diagonal bonds) does not; such a piece at the rear, between the two thresholds, would count as
substantial in the strip and not in the full width. ``check_strip`` refuses that end state
too.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

from lsmstudy.model.case import AUTO

MIN_COLUMNS = 3


@dataclass(frozen=True)
class Strip:
    """The strip a case runs on: ``columns`` of the ``full_columns`` the case asks for."""

    columns: int
    full_columns: int
    d: float

    @property
    def copies(self) -> int:
        return self.full_columns // self.columns

    @property
    def width(self) -> float:
        """The strip's width (m)."""
        return self.columns * self.d

    def used(self) -> dict:
        """The ``used.*`` attributes that record the reduction."""
        return {
            "numerics.strip": "true",
            "numerics.strip_width": self.width,
            "numerics.strip_columns": self.columns,
            "numerics.strip_copies": self.copies,
        }


def width_blockers(case: dict) -> list[str]:
    """Why the width of a resolved case matters (empty: it does not).

    Every key of ``model.case.SCHEMA`` was weighed: the material, the particle diameter, the
    length, the drive (flyer of any material, or piston: whole rows at one velocity), the rear
    face (free, absorbing: a dashpot on every rear particle alike, trap: a plate of whole rows),
    fracture criterion and energies, numerics and outputs act on every column alike. What
    varies across the width is the microstructure (the seed's draws): voids, grains and the
    Weibull disorder of bond energies.
    """
    why = []
    if case["voids"]["porosity"] > 0:
        why.append("voids")
    if case["grains"]["size"] > 0:
        why.append("grains")
    if case["fracture"]["weibull_modulus"] > 0:
        why.append("bond disorder (Weibull)")
    return why


def strip_columns(n_cols: int) -> int:
    """The fewest columns (at least MIN_COLUMNS) that divide ``n_cols``: n_cols itself where
    none does."""
    for m in range(MIN_COLUMNS, n_cols // 2 + 1):
        if n_cols % m == 0:
            return m
    return n_cols


def plan_strip(case: dict, n_cols: int, d: float) -> Strip | None:
    """The strip of a resolved case of ``n_cols`` columns of diameter ``d``; None where it
    runs at the full width (the width matters, ``numerics.strip = "off"``, or no narrower
    strip divides the width)."""
    if case["numerics"].get("strip", AUTO) == "off" or width_blockers(case):
        return None
    m = strip_columns(n_cols)
    if m >= n_cols:
        return None
    return Strip(m, n_cols, d)


def strip_case(case: dict, strip: Strip) -> dict:
    """The resolved case the strip runs: the same, ``sample.width`` its own."""
    out = copy.deepcopy(case)
    out["sample"]["width"] = strip.width
    return out
