"""Write a generated campaign in the field format, and its truth beside it.

``write_campaign(result, out_dir)`` writes ``out_dir/`` (campaign.toml,
sensors.csv, passages.csv when configured, data/*.csv or data/*.tdms) into
a temporary folder next to ``out_dir`` and renames it into place, then
writes ``out_dir.truth.json`` and ``out_dir.truth.nc`` (each through a
temporary file).  The campaign folder says nothing about the effects.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from loadshare.atomic import atomic_path

from loadshare.errors import InputError
from loadshare.synth.textio import format_table


# ----------------------------------------------------------------------------- TOML
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError("TOML cannot hold a non-finite number")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps_toml(doc: dict) -> str:
    """Minimal TOML writer for nested tables of scalars and lists."""
    lines = []

    def table(prefix, d):
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict)}
        subs = {k: v for k, v in d.items() if isinstance(v, dict)}
        if prefix and scalars:
            lines.append(f"[{prefix}]")
        for k, v in scalars.items():
            lines.append(f"{k} = {_toml_value(v)}")
        if prefix and scalars:
            lines.append("")
        for k, v in subs.items():
            table(f"{prefix}.{k}" if prefix else k, v)

    table("", doc)
    return "\n".join(lines).rstrip() + "\n"


# ----------------------------------------------------------------------------- logs
#: rows per formatted block of a CSV log (bounds the text buffer of a long continuous log)
CSV_BLOCK_ROWS = 100_000


def log_times(log: dict) -> np.ndarray:
    """Time column of a log [s]: the uniform clock plus the stamp jitter, if any."""
    t = log["t0_s"] + log["dt_s"] * np.arange(log["n"])
    jit = log.get("time_jitter_s")
    return t if jit is None else t + jit


def write_csv_log(path, log: dict, delimiter: str = ",", comments=()) -> None:
    """One wide CSV log: ``time_s`` then one raw-value column per channel.

    Times carry 6 decimals (8 with stamp jitter, which is a fraction of a
    microsecond at 5 kHz); each channel the decimals of ``log["decimals"]``
    (6 by default, 0 for integer counts); a missing sample (NaN) is an
    empty cell."""
    names = list(log["channels"])
    t = log_times(log)
    dec = [8 if log.get("time_jitter_s") is not None else 6] + [int(log.get("decimals", {}).get(c, 6))
                                                                  for c in names]
    cols = [np.asarray(log["channels"][c], float) for c in names]
    with open(path, "wb") as fh:
        for line in comments:
            fh.write(f"# {line}\n".encode())
        fh.write((delimiter.join(["time_s"] + names) + "\n").encode())
        for a in range(0, log["n"], CSV_BLOCK_ROWS):
            b = min(a + CSV_BLOCK_ROWS, log["n"])
            fh.write(format_table(np.column_stack([t[a:b]] + [c[a:b] for c in cols]), dec, delimiter))


def write_tdms_log(path, log: dict) -> None:
    """One TDMS log: group = DAQ module, channel waveform properties set.

    Volts and physical values are written as float64 (``unit_string`` V or
    the channel unit), ADC counts as int32 without a unit."""
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    kind = log.get("raw_values", "volts")
    with TdmsWriter(str(path)) as w:
        objs = [RootObject(properties={"name": log["stem"]}), GroupObject(log["module"])]
        for name, raw in log["channels"].items():
            props = {"wf_start_offset": float(log["t0_s"]), "wf_increment": float(log["dt_s"]),
                     "wf_samples": int(log["n"])}
            if kind == "counts":
                data = np.asarray(raw, dtype=np.int32)
            else:
                data = np.asarray(raw, dtype=np.float64)
                props["unit_string"] = "V" if kind == "volts" else log["unit"][name]
            objs.append(ChannelObject(log["module"], name, data, properties=props))
        w.write_segment(objs)


# ----------------------------------------------------------------------------- campaign
def _sensors_csv(channels) -> str:
    head = "channel,quantity,unit,sleeper,x_m,y_m,side,depth_m,gain,offset"
    rows = [head]
    for c in channels:
        depth = "" if c.depth_m is None or not np.isfinite(c.depth_m) else f"{c.depth_m:g}"
        rows.append(f"{c.name},{c.quantity},{c.unit},{c.sleeper},{c.x_m:.4f},{c.y_m:.4f},{c.side},{depth},"
                    f"{c.gain:.10g},{c.offset:.10g}")
    return "\n".join(rows) + "\n"


def _passages_csv(result) -> str:
    cfg = result.config
    rows = ["passage,t_start_s,t_end_s,consist,direction,speed_kmh"]
    for p in result.passages:
        ts = [t for times in p["axle_times_s"].values() for t in times]
        t0 = math.floor((min(ts) - 1.0) * 10) / 10
        t1 = math.ceil((max(ts) + 1.0) * 10) / 10
        rows.append(f"{p['passage']},{t0:.1f},{t1:.1f},{p['consist']},{p['direction']:+d},{p['speed_kmh_crew']:g}")
    return "\n".join(rows) + "\n"


def _write_truth_nc(path, result) -> None:
    import xarray as xr

    A = result.truth_arrays
    labels = [str(k) for k in range(1, A["support_reaction"].shape[1] + 1)]
    ds = xr.Dataset(
        {
            "passage": (("time",), A["passage"]),
            "support_reaction": (("time", "sleeper", "half"), A["support_reaction"].astype(np.float32),
                                 {"units": "N", "long_name": "ballast support reaction under each sleeper half "
                                                             "(upward on the sleeper)"}),
            "sleeper_displacement": (("time", "sleeper", "point"), A["sleeper_displacement"].astype(np.float32),
                                     {"units": "m", "long_name": "true sleeper displacement at the transducer "
                                                                 "points, positive downward, no noise"}),
            "rail_seat_load": (("time", "half"), A["rail_seat_load"].astype(np.float32),
                               {"units": "N", "long_name": "true railpad force on sleeper 4"}),
            "ballast_acceleration": (("time_acc", "half"), A["ballast_acceleration"].astype(np.float32),
                                     {"units": "m s-2", "long_name": "true ballast acceleration at the "
                                                                      "accelerometers of sleeper 4, before the "
                                                                      "sensor high-pass and noise"}),
        },
        coords={"time": ("time", A["time"], {"units": "s", "long_name": "seconds since campaign start_time"}),
                "time_acc": ("time_acc", A["time_acc"], {"units": "s"}),
                "sleeper": ("sleeper", np.array(labels, dtype=object)),
                "half": ("half", np.array(["L", "R"], dtype=object)),
                "point": ("point", np.array(["L", "C", "R"], dtype=object))},
        attrs={"title": "truth of a synthetic loadshare campaign", "campaign_id": result.truth["campaign_id"],
               "passage_ids": ",".join(p["passage"] for p in result.passages)},
    )
    ds.to_netcdf(path, engine="netcdf4")


def _atomic_file(path: Path, writer) -> None:
    with atomic_path(path) as tmp:
        writer(str(tmp))


def write_campaign(result, out_dir, overwrite: bool = False) -> dict:
    """Write the campaign folder atomically; return the written paths.

    Returns ``{"campaign": out_dir, "truth_json": ..., "truth_nc": ...,
    "files": [log paths]}``.  An existing ``out_dir`` is an error unless
    ``overwrite``.
    """
    out = Path(out_dir)
    if out.exists() and not overwrite:
        raise InputError("output folder exists already (use --force to replace it)", file=str(out))
    out.parent.mkdir(parents=True, exist_ok=True)
    cfg = result.config
    tmp = Path(tempfile.mkdtemp(prefix=out.name + ".", suffix=".tmp", dir=out.parent))
    try:
        (tmp / "data").mkdir()
        (tmp / "campaign.toml").write_text(dumps_toml(result.manifest), encoding="utf-8")
        (tmp / "sensors.csv").write_text(_sensors_csv(result.channels), encoding="utf-8")
        if cfg.write_passages:
            (tmp / "passages.csv").write_text(_passages_csv(result), encoding="utf-8")
        files = []
        for lg in result.logs:
            if cfg.fmt == "csv":
                rel = f"data/{lg['stem']}.csv"
                what = {"volts": "raw values in V", "counts": "raw ADC counts",
                        "physical": "values in channel units"}[lg.get("raw_values", "volts")]
                rec = (f"recording {lg['passage']}" if lg.get("passage") is not None
                       else f"continuous recording of {len(lg['passages'])} trains")
                write_csv_log(tmp / rel, lg, cfg.delimiter,
                              comments=(f"DAQ module {lg['module']}, {rec}",
                                        f"sample rate {1.0 / lg['dt_s']:g} Hz, {what}"))
            else:
                rel = f"data/{lg['stem']}.tdms"
                write_tdms_log(tmp / rel, lg)
            files.append(str(out / rel))
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    tj = out.parent / (out.name + ".truth.json")
    tn = out.parent / (out.name + ".truth.nc")

    def wj(p):
        with open(p, "w", encoding="utf-8") as fh:
            json.dump(result.truth, fh, indent=1)
    _atomic_file(tj, wj)
    _atomic_file(tn, lambda p: _write_truth_nc(p, result))
    return {"campaign": str(out), "truth_json": str(tj), "truth_nc": str(tn), "files": files}
