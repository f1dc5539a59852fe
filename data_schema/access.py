"""Read helpers: the pieces of a campaign other modules ask for."""
from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

from .layout import PASSAGES, SENSORS, SIGNALS, VEHICLES


def signal(tree: xr.DataTree, channel: str) -> xr.DataArray:
    """Values of ``channel`` (SI units) along its stream's ``time`` [s]; lazy."""
    sensors = tree[SENSORS].ds
    names = [str(c) for c in sensors["channel"].values]
    if channel not in names:
        raise KeyError(f"no channel {channel!r} in /sensors (known: {', '.join(names)})")
    stream = str(sensors["stream"].values[names.index(channel)])
    # a stream's scalar coordinates (every channel's place) would all ride along
    # with any one channel; its place is in /sensors and in the attributes.  Only
    # those go: ``time`` stays even where it has no index (reset_coords would drop
    # an unindexed time and leave sample numbers in its place)
    da = tree[f"{SIGNALS}/{stream}"].ds[channel]
    return da.drop_vars([c for c in da.coords if c not in da.dims])


def sensors_frame(tree: xr.DataTree) -> pd.DataFrame:
    """``/sensors`` as a DataFrame indexed by channel."""
    df = tree[SENSORS].ds.to_dataframe()
    df.index = df.index.astype(str)
    return df


def passages_frame(tree: xr.DataTree) -> pd.DataFrame:
    """The per-passage variables of ``/passages`` as a DataFrame indexed by
    passage (empty, with the columns, when the campaign has none yet)."""
    cols = ["t_start_s", "t_end_s", "consist", "direction", "speed_kmh_crew", "speed_mps", "source"]
    if PASSAGES not in tree.children:
        return pd.DataFrame(columns=cols, index=pd.Index([], name="passage"))
    ds = tree[PASSAGES].ds
    one_d = [v for v in ds.data_vars if ds[v].dims == ("passage",)]
    df = ds[one_d].to_dataframe()
    df.index = df.index.astype(str)
    return df


def vehicles(tree: xr.DataTree) -> dict:
    """``{name: {name, axle_positions_m (tuple, m), axle_load_N, front_overhang_m, length_m}}``.

    The mapping has the fields of ``loadshare.ingest.consist.Vehicle`` so that
    ``Vehicle(**entry)`` rebuilds it.
    """
    ds = tree[VEHICLES].ds
    out = {}
    for i, name in enumerate(str(v) for v in ds["vehicle"].values):
        pos = np.asarray(ds["axle_positions_m"].values[i], dtype=float)
        out[name] = {
            "name": name,
            "axle_positions_m": tuple(float(p) for p in pos[np.isfinite(pos)]),
            "axle_load_N": float(ds["axle_load"].values[i]),
            "front_overhang_m": float(ds["front_overhang_m"].values[i]),
            "length_m": float(ds["length_m"].values[i]),
        }
    return out


def streams(tree: xr.DataTree) -> dict:
    """``{stream name: sample_rate_hz}`` of the signal groups."""
    return {name: float(node.attrs["sample_rate_hz"]) for name, node in tree[SIGNALS].children.items()}
