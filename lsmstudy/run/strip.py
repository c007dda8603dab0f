"""The narrowest periodic strip's run-time half (issue 22, item 6): whether a strip's end state
stands for the full width (``check_strip``), and its outputs reported for the full width
(``expand``). Which scenes run on a strip, and why that is the same answer, is
``model.strip``."""

from __future__ import annotations

import numpy as np

from lsmstudy.model.strip import Strip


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
