"""The narrowest periodic strip (issue 22, item 6): a scene with nothing random across its width
runs on a few columns, and its outputs are reported for the width asked for.

Why it is the same answer. The lattice is periodic in y with the period ``n_cols d``. Where
nothing in the scene depends on y (no voids, no grains, no Weibull disorder: every target
particle is the same, the drive and the rear face act on whole rows), the initial state is
invariant under a shift of one column, and so is every later state: each column of the full
width moves as every other, and a strip of ``m`` columns (any ``m`` the lattice allows) holds the
same columns. Floating point can break the symmetry only where a bond's breaking test falls
within round-off of its limit; :func:`check_strip` looks at the strip's end state and refuses
to report it for the full width where the columns did not all break alike (the run is then
done again at the full width, ``used.numerics.strip_note`` says why).

The narrowest strip. ``MIN_COLUMNS`` = 3: a periodic row of two sites would bond each particle
twice to one neighbour (``lattice.triangular_lattice`` refuses it). The other constraints the
kernels set do not bind: the bond kernel's chunks are whole rows (``lattice.row_chunks``:
independent of the width); the contact search puts a strip narrower than three cells in one
cell across and finds its pairs by the minimum image, which is exact while the period is more
than twice the contact range d (3 d is). The strip's columns divide the full width's, so that
the full width is whole copies of it: per-particle maps are the strip's tiled, counts the
strip's times the copies (``expand``).

What is reported (every output variable of ``run.dataset.VARIABLES`` is in one of the sets
below; a variable in none of them makes :func:`expand` fail, so a new output must be placed):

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
substantial in the strip and not in the full width. :func:`check_strip` refuses that end state
too.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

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


def check_strip(sim, strip: Strip) -> str | None:
    """Why the strip's end state cannot stand for the full width (None: it can).

    - Every column must have broken alike: the same bonds, in the same steps (round-off can
      break the symmetry only at a breaking test; nothing else in the model is a threshold).
    - No piece of one particle per row may be substantial in the strip (``SUBSTANTIAL_ROWS``
      rows' worth of the strip's particles) behind the rear-most substantial piece that wraps
      the width (``run.diagnostics.assess``: such a piece would be substantial in the strip and
      not in the full width, and would move the rear piece). Pieces only split in a run, so the
      end state bounds every earlier one: the rear-most wrapping piece was at least as far back
      before, and a piece of one particle per row lies in rows whose row bonds have broken.
    """
    from lsmstudy.kernels.pieces import piece_labels
    from lsmstudy.run.diagnostics import SUBSTANTIAL_ROWS

    sc = sim.scene
    lat = sc.lattice
    m = lat.n_cols
    grid = (3, lat.n_rows, m)
    state = np.asarray(sim.slots.state).reshape(grid)
    step = np.asarray(sim.slots.break_step).reshape(grid)
    if not (np.all(state == state[:, :, :1]) and np.all(step == step[:, :, :1])):
        return "the strip's columns did not all break alike (a breaking test within round-off)"
    first = -lat.row_start
    rows = slice(first, first + sc.n_target_rows)
    label = piece_labels(lat.bond_j, sim.slots.state, sc.is_target)
    lab = label.reshape(lat.n_rows, m)[rows]
    # a piece wraps the width where it holds a whole row (column invariance: then every row it
    # meets); substantial with SUBSTANTIAL_ROWS rows of it
    wraps = lab[:, 0] == lab[:, 1]
    ids, counts = np.unique(lab[wraps, 0], return_counts=True)
    big = set(ids[counts >= SUBSTANTIAL_ROWS].tolist())
    held = np.flatnonzero([wraps[r] and lab[r, 0] in big for r in range(lab.shape[0])])
    behind = held[-1] + 1 if held.size else 0
    # rows whose row bonds (direction 0) are broken: where a piece of one particle per row can be
    loose = state[0, rows, 0] != 1
    run = 0
    for r in range(behind, lab.shape[0]):
        run = run + 1 if loose[r] else 0
        if run >= SUBSTANTIAL_ROWS * m:
            return (
                "a column of fragments behind the rear piece is substantial in the strip "
                f"({SUBSTANTIAL_ROWS} rows' worth of its particles) and would not be in the full "
                "width"
            )
    return None


# -- the outputs for the full width --------------------------------------------------------
KEEP = frozenset(
    {
        "free_surface_velocity",
        "probe_velocity",
        "probe_stress",
        "energy_error",
        "damage_fraction",
        "compile_time",
        "n_steps",
        "time_step",
        "max_time_step_factor",
        "sample_length",
        "flyer_thickness",
        "longitudinal_wave_speed",
        "shear_wave_speed",
        "pullback_velocity",
        "spall_strength",
        "settled",
        "final_damage_rate",
        "max_energy_error",
        "damage_profile",
        "slab_severed",
        "damaged_depth",
        "shielded_depth",
        "severe_fracture",
        "rear_crack_depth",
        "n_pieces",  # pieces holding a whole row: those wrap the width, as many in either
        "damage_profile_shear",
        "damage_profile_tensile",
        "damage_profile_compression",
        "damage_profile_release",
        "compressive_damaged_depth",
        "slab_spall",
        "n_spall_planes",
        "spall_plane_depth",
        "shear_damage_fraction",
        "tensile_damage_fraction",
        "measured_porosity",
        "n_voids",
        "void_collapse_profile",
        "collapsed_void_fraction",
        "near_collapsed_fraction",
        "far_collapsed_fraction",
        "far_intact_fraction",
        "snapshot_time",
    }
)
SCALE = frozenset(
    {
        "n_particles",
        "n_bonds",
        "trap_energy",
        "trap_momentum",
        "kinetic_energy",
        "strain_energy",
        "fracture_energy",
        "friction_energy",
        "damping_energy",
        "absorbed_energy",
        "drive_work",
    }
)
RUN = frozenset({"wall_time", "loop_time", "particle_steps_per_second", "n_contact_rebuilds"})
TILE_PARTICLE = frozenset(
    {
        "particle_depth",
        "particle_y",
        "particle_damage",
        "particle_shear_damage",
        "particle_tensile_damage",
        "snapshot_x",
        "snapshot_y",
        "snapshot_damage",
        "snapshot_shear_damage",
        "snapshot_tensile_damage",
        "snapshot_velocity_x",
        "snapshot_velocity_y",
        "snapshot_stress",
    }
)
TILE_BOND = frozenset({"break_time", "break_tension", "break_depth", "break_y"})
# per void: a case with voids never runs on a strip
NEVER = frozenset({"void_area_ratio", "void_state", "void_depth", "void_size"})
COORDS = frozenset({"time", "probe", "depth", "void", "broken_bond", "snapshot_time"})


def _full_lattice(case: dict, strip: Strip):
    """The full width's lattice (rest positions and slots; cheap: no state), and its rows."""
    from lsmstudy.model.lattice import triangular_lattice
    from lsmstudy.model.scene import geometry, trap_rows

    _, spr, n_rows, n_cols, n_flyer = geometry(case)
    n_trap = trap_rows(case, n_rows, n_flyer, spr.d)
    lat = triangular_lattice(-n_flyer, n_flyer + n_rows + n_trap, n_cols, spr.d, periodic=True)
    return lat, n_flyer, n_rows


def expand(out: dict, strip: Strip, case: dict, sim) -> dict:
    """The outputs of a strip's run (``Simulation.run``'s data and coords; ``sim`` the
    Simulation, at its end) for the width the resolved ``case`` asks for; edits ``out`` in
    place and returns it."""
    data, coords = out["data"], out["coords"]
    unplaced = set(data) - KEEP - SCALE - RUN - TILE_PARTICLE - TILE_BOND
    unplaced |= set(coords) - COORDS
    if unplaced or NEVER & set(data):
        raise AssertionError(
            f"strip: no rule for {sorted(unplaced | (NEVER & set(data)))} (model.strip)"
        )
    k = strip.copies
    m = strip.columns
    lat, n_flyer, n_rows = _full_lattice(case, strip)
    n_cols = lat.n_cols
    # target particles, full grid row-major: the strip's particle of the same row, column mod m
    r = np.repeat(np.arange(n_rows), n_cols)
    c = np.tile(np.arange(n_cols), n_rows)
    to_strip = r * m + c % m
    first = n_flyer * n_cols
    keep = np.arange(first, first + n_rows * n_cols)
    for name in SCALE & set(data):
        value = data[name]
        data[name] = value * k if not np.isscalar(value) else type(value)(value * k)
    for name in TILE_PARTICLE & set(data):
        data[name] = np.take(data[name], to_strip, axis=-1)
    # rest positions as the full lattice gives them (the same float32 bits as a full run)
    data["particle_depth"] = lat.x[keep].astype(np.float32)
    data["particle_y"] = lat.y[keep].astype(np.float32)
    if "snapshot_y" in data:
        shift = ((c // m) * strip.width).astype(np.float64)
        data["snapshot_y"] = (data["snapshot_y"].astype(np.float64) + shift).astype(np.float32)
    if "break_time" in data:
        from lsmstudy.run.failure import broken_bonds

        _tile_bonds(data, coords, lat, strip, broken_bonds(sim)[0])
    return out


def _tile_bonds(data, coords, lat, strip: Strip, strip_slots: np.ndarray) -> None:
    """The broken bonds of the full width (``run.failure``'s order: slot index, b = k n + p)
    from the strip's (``strip_slots``, in that order): each stands for its ``copies``
    columns. Their rest midpoints are the full lattice's own arithmetic (``run.failure``)."""
    m = strip.columns
    n_cols = lat.n_cols
    n_full = lat.n_particles
    n_strip = lat.n_rows * m
    kind = strip_slots // n_strip
    p = strip_slots % n_strip
    row, col = p // m, p % m
    # each strip slot -> its copies, ordered as the full width's slot indices
    copies = np.arange(strip.copies)
    full_p = (row[:, None] * n_cols + col[:, None] + copies[None, :] * m).ravel()
    full_b = np.repeat(kind, strip.copies) * n_full + full_p
    order = np.argsort(full_b, kind="stable")
    src = np.repeat(np.arange(strip_slots.size), strip.copies)[order]
    b = full_b[order]
    for name in ("break_time", "break_tension"):
        data[name] = data[name][src]
    near = b % n_full
    far = lat.bond_j[b].astype(np.int64)
    depth = lat.x[near]
    data["break_depth"] = (0.5 * (depth + lat.x[far])).astype(np.float32)
    dy = lat.y[far] + lat.bond_image[b] * lat.width - lat.y[near]
    data["break_y"] = np.mod(lat.y[near] + 0.5 * dy, lat.width).astype(np.float32)
    coords["broken_bond"] = np.arange(b.size)
