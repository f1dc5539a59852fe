"""Opening and saving campaign files (netCDF4 read as an ``xarray.DataTree``).

Saving is atomic: the tree is written to a temporary file beside the target
and renamed over it, so a reader never sees a half-written campaign and a
failure leaves the previous file untouched.
"""
from __future__ import annotations

import contextlib
import inspect
import os
import tempfile
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import xarray as xr

from .build import describe
from .errors import CampaignFileError, SchemaError
from .layout import PASSAGES


# xarray's option to open without building the coordinate indexes (2025 on)
_CAN_SKIP_INDEXES = "create_default_indexes" in inspect.signature(xr.open_datatree).parameters


#: chunk cache per variable [bytes] of a campaign opened for windowed reads
WINDOW_CHUNK_CACHE = 1 << 21


def open_campaign(path, chunks=None, *, indexes=True, time_index=True) -> xr.DataTree:
    """Open a campaign file lazily.

    ``chunks`` is handed to xarray: ``None`` gives lazily indexed arrays
    (nothing is read until asked), a dict such as ``{"time": 2**20}`` gives
    dask arrays so that analyses can stream over a campaign larger than
    memory.  The time coordinate stays float seconds since ``start_time``
    (``decode_times=False``).  ``indexes=False`` skips building the
    coordinate indexes, which reads every time coordinate in full: for a
    look at the structure only (validation, a summary) of a large file.
    ``time_index=False`` builds every index but those of ``time``: a
    campaign larger than memory is then read window by window (the time
    coordinates stay on disk, 8 bytes per sample and stream).
    """
    path = Path(path)
    if not path.is_file():
        raise CampaignFileError(f"{path}: no such file")
    with open(path, "rb") as fh:
        magic = fh.read(8)
    if not magic.startswith(b"\x89HDF\r\n\x1a\n"):
        raise CampaignFileError(f"{path}: not a netCDF4 campaign file")
    try:
        lazy_time = indexes and not time_index and _CAN_SKIP_INDEXES
        if not time_index or not indexes:
            # windows (and validation's slices) are read in time order, so a variable needs
            # room for about one chunk; the library's default (64 MiB per variable in
            # netCDF-C 4.10) would hold a whole time coordinate, growing with the campaign
            import netCDF4

            netCDF4.set_chunk_cache(WINDOW_CHUNK_CACHE, 37, 1.0)
        kw = {} if (indexes and not lazy_time) or not _CAN_SKIP_INDEXES else {"create_default_indexes": False}
        tree = xr.open_datatree(path, engine="netcdf4", decode_times=False, chunks=chunks, **kw)
        if lazy_time:
            indexed = tree.map_over_datasets(_index_all_but_time)
            indexed.set_close(tree.close)
            tree = indexed
        return tree
    except (OSError, ValueError) as exc:
        raise CampaignFileError(f"{path}: cannot be opened as a campaign ({exc})") from None


def _index_all_but_time(ds):
    for dim in ds.dims:
        if dim != "time" and dim in ds.coords and dim not in ds.xindexes:
            ds = ds.set_xindex(dim)
    return ds


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; rename it over ``path`` on
    success, delete it on error (this package's one way of writing a file)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".tmp-")
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # the mode a new file gets, not mkstemp's private one
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_campaign(tree: xr.DataTree, path, check: bool = True) -> Path:
    """Write ``tree`` to ``path`` atomically (temporary file, then rename).

    With ``check`` the tree is validated first and :class:`SchemaError`
    (listing every problem) is raised before anything is written.
    """
    from .validate import validate

    path = Path(path)
    if check:
        problems = validate(tree)
        if problems:
            raise SchemaError(problems)
    with atomic_path(path) as tmp:
        tree.to_netcdf(tmp, engine="netcdf4")
    return path


def assign_scalar_text(var, value: str) -> None:
    """Write ``value`` into a scalar (0-d) text variable of netCDF4.

    The releases this was first written against took a scalar string only
    by index (``v[0]``); netCDF4 1.7.6 refuses that and takes it only whole
    (``v[...]``), so both are tried, whole first."""
    try:
        var[...] = value
    except (IndexError, TypeError, ValueError):
        var[0] = value


def _copy_group(src, dst, skip, slice_len=1 << 20):
    """Copy a netCDF4 group tree raw (no masking or scaling), slice by slice."""
    dst.setncatts({k: src.getncattr(k) for k in src.ncattrs()})
    for name, dim in src.dimensions.items():
        dst.createDimension(name, None if dim.isunlimited() else len(dim))
    for name, var in src.variables.items():
        var.set_auto_maskandscale(False)
        kw = {}
        chunking = var.chunking()
        if chunking == "contiguous":
            kw["contiguous"] = True
        elif chunking:
            kw["chunksizes"] = chunking
        filters = var.filters() or {}
        if filters.get("zlib"):
            kw.update(zlib=True, complevel=filters.get("complevel", 4), shuffle=filters.get("shuffle", False))
        attrs = {k: var.getncattr(k) for k in var.ncattrs()}
        fill = attrs.pop("_FillValue", None)
        out = dst.createVariable(name, var.datatype, var.dimensions, fill_value=fill, **kw)
        out.set_auto_maskandscale(False)
        out.setncatts(attrs)
        if isinstance(chunking, (list, tuple)):
            # copied in order, so one chunk of room each: memory stays that of one slice,
            # not of every variable's cache held until the file closes
            room = int(np.prod(chunking)) * var.dtype.itemsize + (1 << 16) if var.dtype != str else 1 << 20
            for v in (var, out):
                v.set_var_chunk_cache(size=room, nelems=37, preemption=1.0)
        if var.ndim == 0 and var.dtype == str:
            assign_scalar_text(out, var.getValue())
        elif var.ndim == 0:
            out.assignValue(var.getValue())
        elif var.ndim == 1 or var.dtype == str:
            for a in range(0, var.shape[0] or 0, slice_len):
                out[a: a + slice_len] = var[a: a + slice_len]
        else:
            step = max(1, slice_len // max(1, int(np.prod(var.shape[1:]))))
            for a in range(0, var.shape[0], step):
                out[a: a + step] = var[a: a + step]
    for name, grp in src.groups.items():
        if f"{grp.path}" in skip:
            continue
        _copy_group(grp, dst.createGroup(name), skip, slice_len)


def write_passages(path, passages: xr.Dataset) -> Path:
    """Replace the ``/passages`` group of the campaign file ``path`` atomically.

    HDF5 cannot delete a group in place, so every other group is copied raw,
    slice by slice (memory stays bounded), to a temporary file beside the
    original; the new ``/passages`` is added and the copy renamed over the
    original.  ``passages`` is usually built by
    :func:`data_schema.build.passages_dataset`; it is validated first (and
    :class:`SchemaError` raised) against the file's vehicle types.
    """
    import netCDF4

    from .validate import validate_passages

    path = Path(path)
    if not path.is_file():
        raise CampaignFileError(f"{path}: no such file")
    with atomic_path(path) as tmp:
        with netCDF4.Dataset(path, "r") as src:
            vehicles = None
            if "vehicles" in src.groups and "vehicle" in src.groups["vehicles"].variables:
                vehicles = set(str(v) for v in src.groups["vehicles"].variables["vehicle"][:])
            problems = validate_passages(passages, vehicles)
            if problems:
                raise SchemaError(problems)
            passages = describe(passages.copy(), PASSAGES)
            with netCDF4.Dataset(tmp, "w", format="NETCDF4") as dst:
                _copy_group(src, dst, {f"/{PASSAGES}"})
                if "history" in src.ncattrs():  # CF 2.6.2: the audit trail of the file
                    now = datetime.now(timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")
                    dst.history = f"{src.history}\n{now} /{PASSAGES} replaced ({passages.sizes['passage']} passages)"
        passages.to_netcdf(tmp, mode="a", group=PASSAGES, engine="netcdf4")
    return path
