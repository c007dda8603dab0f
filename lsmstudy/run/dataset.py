"""The output variables, each declared once (dims, units, long name), and netCDF in and out.

Every dataset lsmstudy writes takes its metadata from :data:`VARIABLES`; a name not declared
here cannot be written. Energies are per unit thickness (J m-1), as every extensive quantity of
the 2D model.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from lsmstudy.kernels.state import LEDGER

# name: (dims, units, long_name)
VARIABLES: dict[str, tuple[tuple[str, ...], str, str]] = {
    "time": (("time",), "s", "time since impact"),
    "probe": (("probe",), "m", "depth of the probe plane below the impact face"),
    "depth": (("depth",), "m", "depth of the slab centre below the impact face"),
    "free_surface_velocity": (("time",), "m s-1", "mean x-velocity of the rear row"),
    "probe_velocity": (("probe", "time"), "m s-1", "mean x-velocity in a 2d slab at the probe"),
    "probe_stress": (
        ("probe", "time"),
        "Pa",
        "mean virial stress sigma_xx in a 2d slab at the probe, compression positive",
    ),
    # the energy ledger, in its declared order (kernels.state.LEDGER)
    **{name: (("time",), "J m-1", long_name) for name, _, long_name in LEDGER},
    "energy_error": (
        ("time",),
        "1",
        "|kinetic + strain + dissipated - initial - drive work| / (initial + drive work)",
    ),
    "damage_fraction": (("time",), "1", "broken / initial bonds in the target"),
    "wall_time": ((), "s", "wall-clock time of the whole run"),
    "loop_time": (
        (),
        "s",
        "wall-clock time of the time loop alone (with the output samples where a small scene "
        "takes them inside it)",
    ),
    "compile_time": ((), "s", "numba compilation (or cache load) time of this process"),
    "n_particles": ((), "1", "number of particles present (flyer and target, voids excluded)"),
    "n_bonds": ((), "1", "number of bonds at the start"),
    "n_steps": ((), "1", "number of time steps"),
    "particle_steps_per_second": (
        (),
        "s-1",
        "present particles times steps per second of the time loop (of the lattice that ran: "
        "a periodic strip's where used.numerics.strip is true)",
    ),
    "time_step": ((), "s", "time step dt"),
    "max_time_step_factor": ((), "1", "largest stable time-step factor of this lattice"),
    "sample_length": ((), "m", "distance from the impact face to the rear row"),
    "flyer_thickness": ((), "m", "flyer thickness as built (0 for a piston)"),
    "longitudinal_wave_speed": ((), "m s-1", "long-wave longitudinal speed c_L of the lattice"),
    "shear_wave_speed": ((), "m s-1", "long-wave shear speed c_S of the lattice"),
    "n_contact_rebuilds": ((), "1", "contact pair-list rebuilds"),
    "pullback_velocity": (
        (),
        "m s-1",
        "free-surface velocity drop from the plateau level to the minimum before the spall "
        "rebound (NaN without a rebound or a spall plane; the attribute spall says why)",
    ),
    "spall_strength": ((), "Pa", "spall strength rho c_L du / 2 (NaN where du is)"),
    "settled": (
        (),
        "1",
        "1 if the end state had stopped changing over the last settling window, 0 if not",
    ),
    "final_damage_rate": ((), "s-1", "d(damage_fraction)/dt over the last settling window"),
    "max_energy_error": ((), "1", "largest energy_error of the run"),
    "damage_profile": (
        ("depth",),
        "1",
        "broken / initial target bonds per slab at the end, balanced over the bond directions",
    ),
    "slab_severed": (
        ("depth",),
        "1",
        "1 where a through-crack (or fragmentation) severs the sample across the slab",
    ),
    "damaged_depth": (
        (),
        "m",
        "depth of the contiguous run of severely fractured slabs from the impact face",
    ),
    "shielded_depth": (
        (),
        "m",
        "depth of the contiguous run of slabs ending at the rear face that are free of severe "
        "fracture and hold together with the rear face (NaN: no severe fracture anywhere)",
    ),
    "severe_fracture": (
        (),
        "1",
        "1 if any slab is severely fractured or the sample is severed, 0 if none is",
    ),
    "rear_crack_depth": (
        (),
        "m",
        "depth of the front edge of the piece that holds the rear face (the crack or fragmented "
        "zone that severs it); NaN where one piece spans the sample",
    ),
    "n_pieces": ((), "1", "pieces of the target that each hold a whole row"),
    "trap_energy": (
        (),
        "J m-1",
        "energy the trap plate holds at the end (kinetic and strain): what the shock carried out "
        "through the rear face (0 without a trap, rear = trap)",
    ),
    "trap_momentum": ((), "kg s-1", "x-momentum the trap plate holds at the end, per m"),
    # failure by mode and by phase (lsmstudy.run.failure)
    "damage_profile_shear": (
        ("depth",),
        "1",
        "broken / initial target bonds per slab that broke in shear (tensile share of the "
        "breaking energy below 1/2)",
    ),
    "damage_profile_tensile": (
        ("depth",),
        "1",
        "broken / initial target bonds per slab that broke in tension (tensile share 1/2 or more)",
    ),
    "damage_profile_compression": (
        ("depth",),
        "1",
        "broken / initial target bonds per slab that broke before any release wave reached it",
    ),
    "damage_profile_release": (
        ("depth",),
        "1",
        "broken / initial target bonds per slab that broke after a release wave reached it",
    ),
    "compressive_damaged_depth": (
        (),
        "m",
        "depth of the contiguous run of slabs from the impact face whose shear-mode damage "
        "is severe (the crushed zone)",
    ),
    "slab_spall": (
        ("depth",),
        "1",
        "1 where a spall plane crosses the slab: severed, its bonds broken mostly in tension",
    ),
    "n_spall_planes": ((), "1", "number of spall planes (adjacent spall slabs count as one)"),
    "spall_plane_depth": (
        (),
        "m",
        "depth of the rear-most spall plane's slab centre (NaN: no spall plane)",
    ),
    "shear_damage_fraction": ((), "1", "target bonds broken in shear / initial target bonds"),
    "tensile_damage_fraction": (
        (),
        "1",
        "target bonds broken in tension / initial target bonds",
    ),
    "particle_shear_damage": (
        ("particle",),
        "1",
        "bonds of each target particle broken in shear / its initial bonds",
    ),
    "particle_tensile_damage": (
        ("particle",),
        "1",
        "bonds of each target particle broken in tension / its initial bonds",
    ),
    "broken_bond": (("broken_bond",), "1", "number of the broken target bond"),
    "break_time": (("broken_bond",), "s", "time since impact at which the bond broke"),
    "break_tension": (
        ("broken_bond",),
        "1",
        "tensile share E_n / (E_n + E_s) of the energy that broke the bond",
    ),
    "break_depth": (("broken_bond",), "m", "rest depth of the broken bond's midpoint"),
    "break_y": (("broken_bond",), "m", "rest y of the broken bond's midpoint"),
    "measured_porosity": ((), "1", "removed / lattice sites of the target, as built"),
    "n_voids": ((), "1", "number of voids"),
    "void": (("void",), "1", "void number"),
    "void_area_ratio": (
        ("void",),
        "1",
        "current / initial area of the polygon of the void's held rim particles",
    ),
    "void_state": (
        ("void",),
        "1",
        "state of the void at the end: 0 intact, 1 cracked, 2 collapsed",
    ),
    "void_depth": (("void",), "m", "depth of the void centre below the impact face"),
    "void_size": (("void",), "m", "void diameter"),
    "void_collapse_profile": (("depth",), "1", "collapsed / all voids per slab, at the end"),
    "collapsed_void_fraction": ((), "1", "collapsed / all voids, at the end"),
    "near_collapsed_fraction": ((), "1", "collapsed / all voids centred in the near half"),
    "far_collapsed_fraction": ((), "1", "collapsed / all voids centred in the far half"),
    "far_intact_fraction": ((), "1", "intact / all voids centred in the far half"),
    "particle_depth": (("particle",), "m", "rest depth of each target particle"),
    "particle_y": (("particle",), "m", "rest y of each target particle"),
    "particle_damage": (("particle",), "1", "broken / initial bonds of each target particle"),
    # field snapshots (outputs.snapshots; lsmstudy.run.snapshots), float32, compressed on disk
    "snapshot_time": (("snapshot",), "s", "time of the snapshot since impact"),
    "snapshot_x": (("snapshot", "particle"), "m", "x position of each target particle"),
    "snapshot_y": (("snapshot", "particle"), "m", "y position of each target particle"),
    "snapshot_damage": (
        ("snapshot", "particle"),
        "1",
        "broken / initial bonds of each target particle",
    ),
    "snapshot_shear_damage": (
        ("snapshot", "particle"),
        "1",
        "bonds of each target particle broken in shear / its initial bonds",
    ),
    "snapshot_tensile_damage": (
        ("snapshot", "particle"),
        "1",
        "bonds of each target particle broken in tension / its initial bonds",
    ),
    "snapshot_velocity_x": (("snapshot", "particle"), "m s-1", "x-velocity of each particle"),
    "snapshot_velocity_y": (("snapshot", "particle"), "m s-1", "y-velocity of each particle"),
    "snapshot_stress": (
        ("snapshot", "particle"),
        "Pa",
        "virial stress sigma_xx of each target particle (bonds and contacts), compression positive",
    ),
}
# written with zlib (level 4, shuffled): the snapshots are most of a case file's bytes
COMPRESSED_DIMS = {"snapshot", "broken_bond"}


def compressed(dims) -> bool:
    return bool(COMPRESSED_DIMS & set(dims))


def flatten_case(case: dict, prefix: str = "") -> dict:
    """{"sample": {"length": 1}} -> {"sample.length": 1}; None and bools as strings, lists as
    float arrays."""
    out = {}
    for key, value in case.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten_case(value, name + "."))
        elif value is None:
            out[name] = "none"
        elif isinstance(value, bool):
            out[name] = "true" if value else "false"
        elif isinstance(value, list | tuple):
            out[name] = np.asarray(value, float)  # a list of times (outputs.snapshots)
        else:
            out[name] = value
    return out


# CF: what kind of axis each coordinate is (CF-1.8 sections 4 and 5). ``depth`` and ``probe``
# are distances below the impact face, which the 2D model's x runs along: a depth, positive
# into the sample.
CF_AXES = {
    "time": {"standard_name": "time", "axis": "T"},
    "depth": {"standard_name": "depth", "positive": "down", "axis": "Z"},
    "probe": {"standard_name": "depth", "positive": "down", "axis": "Z"},
}
# Time since impact, on disk. CF wants a time axis (and the compliance checker a dimension
# named "time") in "<unit> since <reference>"; calendar "none" (CF-1.8 4.4.1: no calendar, as
# for an idealised run) says the numbers are no dates. xarray decodes a units string holding
# the lower-case word "since" into dates, and refuses calendar "none": so the keyword is
# written upper-case, which UDUNITS (and so CF and its checker) reads the same, and which
# xarray.open_dataset(path) leaves alone: time opens as float seconds, with no options
# (tests/test_hostile.py checks both readers). CF_TIME_UNITS_OLD is what files written before
# issue 23 hold; :func:`open_dataset` reads either as plain "s".
CF_TIME_UNITS = "s SINCE 2000-01-01 00:00:00"
CF_TIME_UNITS_OLD = "s since 2000-01-01 00:00:00"
TIME_UNITS = ("s", CF_TIME_UNITS, CF_TIME_UNITS_OLD)


def _cf_dtype(value: np.ndarray) -> np.ndarray:
    """int64 (not a CF-1.8 type) as int32, unsigned as signed; bool as int8."""
    if value.dtype == np.bool_:
        return value.astype(np.int8)
    if value.dtype.kind in "iu" and value.dtype.itemsize >= 4 and value.dtype != np.int32:
        info = np.iinfo(np.int32)
        if value.size and (value.min() < info.min or value.max() > info.max):
            raise OverflowError(f"{value.max()} does not fit a netCDF int (int32)")
        return value.astype(np.int32)
    return value


def make_dataset(data: dict, coords: dict, case: dict, attrs: dict | None = None):
    """An xarray Dataset from arrays named in VARIABLES, with the case in its attributes."""
    import xarray as xr

    def var(name, value):
        if name not in VARIABLES:
            raise KeyError(f"{name!r} is not a declared output variable")
        dims, units, long_name = VARIABLES[name]
        meta = {"units": units, "long_name": long_name, **CF_AXES.get(name, {})}
        return xr.Variable(dims, _cf_dtype(np.asarray(value)), meta)

    ds = xr.Dataset(
        {k: var(k, v) for k, v in data.items()},
        coords={k: var(k, v) for k, v in coords.items()},
    )
    ds.attrs["Conventions"] = "CF-1.8"
    ds.attrs["title"] = "lsmstudy lattice-spring plate-impact case"
    ds.attrs["case"] = json.dumps(case, sort_keys=True)
    for key, value in flatten_case(case).items():
        ds.attrs[f"case.{key}"] = value
    ds.attrs.update(attrs or {})
    return ds


def cf_encoding(ds) -> dict:
    """netCDF encoding that CF-1.8 accepts: no int64, no _FillValue on a coordinate."""
    enc = {}
    for name, v in ds.variables.items():
        e = {}
        if v.dtype.kind in "iub" and v.dtype != np.int32 and v.dtype.itemsize >= 4:
            e["dtype"] = "int32"
        if name in ds.coords and v.dtype.kind in "fiu":
            e["_FillValue"] = None
        if compressed(v.dims) and v.ndim > 1:
            e.update(zlib=True, complevel=4, shuffle=True)
        if e:
            enc[name] = e
    return enc


def cf_view(ds):
    """A shallow copy of ``ds`` as it goes to disk: CF types and the time axis's units."""
    out = ds.copy()
    for name, v in out.variables.items():
        if v.dtype.kind in "iub" and v.dtype != np.int32 and v.dtype.itemsize >= 4:
            out[name] = v.copy(data=_cf_dtype(np.asarray(v.values)))
    if "time" in out.coords and out["time"].attrs.get("units") in TIME_UNITS:
        out["time"].attrs.update({**CF_AXES["time"], "units": CF_TIME_UNITS, "calendar": "none"})
    for name in ("depth", "probe"):
        if name in out.coords and out[name].ndim == 1 and out[name].attrs.get("units") == "m":
            out[name].attrs.update(CF_AXES[name])
    return out


def open_dataset(path: str | os.PathLike):
    """A case file or ``study.nc``, loaded, with ``time`` in plain seconds (units "s")."""
    import xarray as xr

    with xr.open_dataset(path, engine="netcdf4", decode_times=False) as ds:
        ds = ds.load()
    if "time" in ds.coords and ds["time"].attrs.get("units") in TIME_UNITS:
        ds["time"].attrs["units"] = "s"
        ds["time"].attrs.pop("calendar", None)
    return ds


_ATTR_TYPES = (str, int, float, np.integer, np.floating, np.ndarray)


def _plain(ds) -> bool:
    """Whether ``ds`` holds only what :func:`_write_direct` encodes exactly as xarray would:
    float, int and string variables, and str or numeric attributes."""
    for v in ds.variables.values():
        if v.dtype.kind == "O":
            if not all(isinstance(x, str) for x in np.asarray(v.values).ravel()):
                return False
        elif v.dtype.kind not in "fi":
            return False
        packed = {"scale_factor", "add_offset", "calendar"} & set(v.encoding)
        if packed or v.encoding.get("dtype", v.dtype) != v.dtype:
            return False
        attrs = v.attrs.values()
        if any(isinstance(a, bool) or not isinstance(a, _ATTR_TYPES) for a in attrs):
            return False
    return not any(isinstance(a, bool) or not isinstance(a, _ATTR_TYPES) for a in ds.attrs.values())


def _write_direct(ds, path: str) -> None:
    """netCDF4 without xarray's encoding machinery (a case file in about half the time):
    _FillValue NaN on float data variables and none on coordinates, the auxiliary coordinates
    named in each variable's ``coordinates`` attribute, as xarray writes them."""
    import netCDF4

    dims = set(ds.dims)
    aux = [n for n in ds.coords if n not in dims]
    with netCDF4.Dataset(path, "w", format="NETCDF4") as nc:
        for d, size in ds.sizes.items():
            nc.createDimension(d, size)
        for name, v in ds.variables.items():
            kind = v.dtype.kind
            coord = name in ds.coords
            fill = np.nan if kind == "f" and not coord else None
            pack = {"zlib": True, "complevel": 4, "shuffle": True}
            pack = pack if compressed(v.dims) and v.ndim > 1 else {}
            var = nc.createVariable(
                name, str if kind == "O" else v.dtype, v.dims, fill_value=fill, **pack
            )
            attrs = dict(v.attrs)
            if not coord:
                linked = [c for c in aux if set(ds.variables[c].dims) <= set(v.dims)]
                if linked:
                    attrs["coordinates"] = " ".join(linked)
            var.setncatts(attrs)
            values = np.asarray(v.values)
            if kind == "O":
                values = values.astype(object)
            var[...] = values
        orphan = [c for c in aux if not any(
            c in (nc.variables[n].getncattr("coordinates").split()
                  if "coordinates" in nc.variables[n].ncattrs() else [])
            for n in ds.data_vars
        )]  # fmt: skip
        attrs = dict(ds.attrs)
        if orphan:
            attrs["coordinates"] = " ".join(orphan)
        nc.setncatts(attrs)


def write_netcdf(ds, path: str | os.PathLike) -> Path:
    """Write atomically: a temporary file in the same folder (with the umask's mode, not
    mkstemp's 0600), then an atomic rename. The file follows CF-1.8 (:func:`cf_view`)."""
    from lsmstudy.run.files import temporary_beside

    path = Path(path)
    tmp = temporary_beside(path)
    try:
        disk = cf_view(ds)
        if _plain(disk):
            _write_direct(disk, tmp)
        else:
            disk.to_netcdf(tmp, engine="netcdf4", encoding=cf_encoding(disk))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
