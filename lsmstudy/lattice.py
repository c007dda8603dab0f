"""The triangular lattice of MODEL.md section 1 and its bonds, periodic in y.

Row k sits at x = k (sqrt(3)/2) d; particle c of row k at y = (c + (k mod 2)/2) d. Particles
are numbered row-major, so bonds (built per particle, in index order) are sorted by the row of
their first particle, which the bond kernel's chunking relies on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ROW_SPACING = math.sqrt(3.0) / 2.0  # in units of d


@dataclass
class Lattice:
    """Particles and bonds (structure of arrays).

    x, y: rest positions [n] (m); row, col: lattice indices [n];
    bond_i, bond_j: ends [n_bonds] (int32); bond_image: y image of j (-1, 0, 1) [n_bonds];
    bond_angle: rest angle phi0 of x_j - x_i [n_bonds] (rad); width: period in y (m, 0 when
    not periodic).
    """

    d: float
    n_cols: int
    row_start: int
    n_rows: int
    x: np.ndarray
    y: np.ndarray
    row: np.ndarray
    col: np.ndarray
    bond_i: np.ndarray
    bond_j: np.ndarray
    bond_image: np.ndarray
    bond_angle: np.ndarray
    width: float

    @property
    def n_particles(self) -> int:
        return self.x.shape[0]

    @property
    def n_bonds(self) -> int:
        return self.bond_i.shape[0]

    def bond_row(self) -> np.ndarray:
        return self.row[self.bond_i]

    def keep_bonds(self, mask: np.ndarray) -> None:
        self.bond_i = self.bond_i[mask]
        self.bond_j = self.bond_j[mask]
        self.bond_image = self.bond_image[mask]
        self.bond_angle = self.bond_angle[mask]


def triangular_lattice(
    row_start: int, n_rows: int, n_cols: int, d: float, periodic: bool = True
) -> Lattice:
    """Rows ``row_start .. row_start + n_rows - 1`` of ``n_cols`` particles each."""
    if n_cols < 3 and periodic:
        raise ValueError("a periodic lattice needs at least 3 particles per row")
    k = np.repeat(np.arange(row_start, row_start + n_rows), n_cols)
    c = np.tile(np.arange(n_cols), n_rows)
    odd = (k % 2).astype(bool)
    x = k * (ROW_SPACING * d)
    y = (c + 0.5 * odd) * d
    index = np.arange(k.size).reshape(n_rows, n_cols)

    candidates = []  # (i, j, image, angle) for each of the 3 forward bonds of every particle
    # along the row: (k, c) -> (k, c + 1), rest angle 90 deg
    cj = c + 1
    img = (cj == n_cols).astype(np.int8)
    candidates.append(
        (cj % n_cols, k - row_start, img, np.full(k.size, math.pi / 2), periodic | (cj < n_cols))
    )
    # to row k + 1: even rows reach columns c (+30 deg) and c - 1 (-30 deg); odd rows reach
    # c (-30 deg) and c + 1 (+30 deg)
    up = np.where(odd, c + 1, c)
    down = np.where(odd, c, c - 1)
    for cc, ang in ((up, math.pi / 6), (down, -math.pi / 6)):
        img = np.where(cc >= n_cols, 1, np.where(cc < 0, -1, 0)).astype(np.int8)
        ok = (k + 1 < row_start + n_rows) & (periodic | (img == 0))
        candidates.append((cc % n_cols, k + 1 - row_start, img, np.full(k.size, ang), ok))

    p = np.arange(k.size)
    bi, bj, bimg, bang, keep = [], [], [], [], []
    for cc, rr, im, ang, ok in candidates:
        rr_safe = np.minimum(rr, n_rows - 1)
        bi.append(p)
        bj.append(index[rr_safe, cc])
        bimg.append(im)
        bang.append(ang)
        keep.append(ok)
    # interleave so that bonds stay sorted by their first particle
    bi = np.stack(bi, 1).ravel()
    bj = np.stack(bj, 1).ravel()
    bimg = np.stack(bimg, 1).ravel()
    bang = np.stack(bang, 1).ravel()
    keep = np.stack(keep, 1).ravel()
    return Lattice(
        d=d,
        n_cols=n_cols,
        row_start=row_start,
        n_rows=n_rows,
        x=x.astype(np.float64),
        y=y.astype(np.float64),
        row=k.astype(np.int32),
        col=c.astype(np.int32),
        bond_i=bi[keep].astype(np.int32),
        bond_j=bj[keep].astype(np.int32),
        bond_image=bimg[keep].astype(np.int8),
        bond_angle=bang[keep].astype(np.float64),
        width=n_cols * d if periodic else 0.0,
    )


def bond_chunks(
    bond_row: np.ndarray, row_start: int, n_rows: int, n_chunks: int = 32
) -> np.ndarray:
    """Bond-index bounds of chunks of whole rows, each at least two rows (see kernels.bonds).

    The bounds depend on the geometry alone, not on the number of threads.
    """
    rows_per_chunk = max(2, math.ceil(n_rows / n_chunks))
    edges = np.arange(row_start, row_start + n_rows + rows_per_chunk, rows_per_chunk)
    starts = np.searchsorted(bond_row, edges, side="left")
    starts[-1] = bond_row.shape[0]
    # empty chunks stay: dropping one would put two chunks of one parity side by side
    return starts.astype(np.int64)


def neighbour_table(n_particles: int, bond_i: np.ndarray, bond_j: np.ndarray):
    """CSR table: the bonds of particle p are nbr_bond[nbr_start[p]:nbr_start[p + 1]]."""
    ends = np.concatenate([bond_i, bond_j])
    bonds = np.concatenate([np.arange(bond_i.size), np.arange(bond_j.size)])
    order = np.argsort(ends, kind="stable")
    counts = np.bincount(ends, minlength=n_particles)
    start = np.zeros(n_particles + 1, np.int64)
    np.cumsum(counts, out=start[1:])
    return start, bonds[order].astype(np.int32), counts
