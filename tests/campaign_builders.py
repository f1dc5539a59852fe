"""Tiny hand-written campaign folders in the field format, for tests.

Signals are analytic so that a test can recompute the expected SI values:
displacement ``raw = 1.5 sin(2 pi 3 t) + 0.2 k`` mm (channel index k),
acceleration ``raw = 0.3 sin(2 pi 40 t)`` g, load ``raw = 50 + 20 sin(2 pi 2 t)`` kN.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

TOML = """\
[campaign]
id = "T-001"
section = "sandy"
start_time = "2021-06-14T10:22:03Z"
notes = "test campaign"
crew_lead = "kept as metadata"

[track]
sleeper_spacing_m = 0.6
sleeper_length_m = 2.5
rail = "CHN60N"
rail_mass_kg_m = 60.64
ballast_depth_m = 0.35

[vehicles.DF4]
axle_positions_m = [0.0, 1.8, 3.6, 11.9, 13.7, 15.5]
axle_load_kN = 225.6
front_overhang_m = 2.5
length_m = 20.5

[vehicles.C70E]
axle_positions_m = [0.0, 1.83, 9.21, 11.04]
axle_load_kN = 225.6
front_overhang_m = 1.468
length_m = 13.976
"""

SENSOR_HEADER = "channel,quantity,unit,sleeper,x_m,y_m,side,depth_m,gain,offset"
SENSORS = [
    "SDL1,displacement,mm,1,0.0,-0.75,L,,1,0",
    "SDC1,displacement,mm,1,0.0,0.0,C,,2,0.1",
    "SDR1,displacement,um,1,0.0,0.75,R,,1,0",
    "ACC4,acceleration,g,4,-1.8,0.0,C,0.2,1,0",
    "LOAD4,rail_seat_load,kN,4,-1.8,-0.75,L,,1,0",
]
#: channel -> (gain, offset, SI factor)
CAL = {"SDL1": (1.0, 0.0, 1e-3), "SDC1": (2.0, 0.1, 1e-3), "SDR1": (1.0, 0.0, 1e-6),
       "ACC4": (1.0, 0.0, 9.80665), "LOAD4": (1.0, 0.0, 1e3)}

PASSAGES = """\
passage,t_start_s,t_end_s,consist,direction,speed_kmh
P1,0.1,0.4,DF4+C70E*2,+1,60
P2,0.5,0.9,C70E,-1,
"""


def raw_signal(channel, t):
    """Raw (uncalibrated) value of a test channel at times t [s]."""
    t = np.asarray(t, dtype=float)
    if channel.startswith("SD"):
        k = {"SDL1": 0, "SDC1": 1, "SDR1": 2}.get(channel, 0)
        amp = 1500.0 if channel == "SDR1" else 1.5  # SDR1 is logged in um
        return np.round(amp * np.sin(2 * np.pi * 3 * t) + 0.2 * k, 6)
    if channel.startswith("ACC"):
        return np.round(0.3 * np.sin(2 * np.pi * 40 * t), 6)
    return np.round(50 + 20 * np.sin(2 * np.pi * 2 * t), 5)


def si_signal(channel, t):
    gain, offset, factor = CAL[channel]
    return factor * (gain * raw_signal(channel, t) + offset)


def write_csv_log(path, t, columns, *, delim=",", header_comments=("# logger: test",), mid_comment_at=None,
                  missing=None, fmt="{:.6f}", time_fmt="{:.6f}"):
    """Write a CSV log; ``missing = {channel: slice or index array}`` writes empty cells there."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    cols = {c: [fmt.format(v) for v in columns[c]] for c in names}
    for c, idx in (missing or {}).items():
        for i in np.arange(len(t))[idx]:
            cols[c][i] = "" if i % 2 else "NaN"
    lines = list(header_comments) + [delim.join(["time_s"] + names)]
    for i, ti in enumerate(t):
        if mid_comment_at is not None and i == mid_comment_at:
            lines.append("# operator note: train approaching")
            lines.append("")
        lines.append(delim.join([time_fmt.format(ti)] + [cols[c][i] for c in names]))
    path.write_text("\n".join(lines) + "\n")
    return path


#: the unit of each test channel's raw values (what a logger puts in unit_string)
RAW_UNITS = {"SDL1": "mm", "SDC1": "mm", "SDR1": "um", "ACC4": "g", "LOAD4": "kN"}


def write_tdms_log(path, groups, units=None):
    """``groups = {group: {channel: (values, t0, dt)}}`` -> a TDMS file.

    Each channel's ``unit_string`` is ``units[channel]`` (default
    :data:`RAW_UNITS`; a channel in neither has none)."""
    from nptdms import ChannelObject, TdmsWriter

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    units = RAW_UNITS if units is None else units
    objs = []
    for g, chans in groups.items():
        for c, (values, t0, dt) in chans.items():
            props = {"wf_start_offset": float(t0), "wf_increment": float(dt)}
            if units.get(c) is not None:
                props["unit_string"] = units[c]
            objs.append(ChannelObject(g, c, np.asarray(values, dtype=np.float64), properties=props))
    with TdmsWriter(path) as w:
        w.write_segment(objs)
    return path


def make_campaign(root, *, fmt="csv", passages=True, duration_s=1.0, disp_rate=2000.0, acc_rate=5000.0,
                  toml=TOML, sensors=None, name="camp"):
    """A complete small campaign: a 2 kHz displacement log and a 5 kHz
    acceleration/load log (CSV, TDMS or ``"mixed"``). Returns the folder."""
    folder = Path(root) / name
    (folder / "data").mkdir(parents=True, exist_ok=True)
    (folder / "campaign.toml").write_text(toml)
    rows = SENSORS if sensors is None else sensors
    (folder / "sensors.csv").write_text("\n".join([SENSOR_HEADER] + rows) + "\n")
    if passages:
        (folder / "passages.csv").write_text(PASSAGES)
    td = np.arange(int(round(duration_s * disp_rate))) / disp_rate
    ta = np.arange(int(round(duration_s * acc_rate))) / acc_rate
    disp = {c: raw_signal(c, td) for c in ("SDL1", "SDC1", "SDR1")}
    acc = {c: raw_signal(c, ta) for c in ("ACC4", "LOAD4")}
    if fmt in ("csv", "mixed"):
        write_csv_log(folder / "data" / "disp.csv", td, disp)
    else:
        write_tdms_log(folder / "data" / "disp.tdms", {"disp": {c: (v, 0.0, 1 / disp_rate) for c, v in disp.items()}})
    if fmt == "csv":
        write_csv_log(folder / "data" / "acc.csv", ta, acc, delim=";")
    else:
        write_tdms_log(folder / "data" / "acc.tdms", {"acc": {c: (v, 0.0, 1 / acc_rate) for c, v in acc.items()}})
    return folder


#: subcommands under test; the CLI is restricted to them so that these tests
#: exercise ``loadshare.commands.cli.main`` itself, independent of the other subcommands
OWN_COMMANDS = ("ingest", "info")

CLI_SNIPPET = ("import sys, loadshare.commands.cli as c; "
               "c.COMMANDS = {k: v for k, v in c.COMMANDS.items() if k in %r}; "
               "sys.exit(c.main(sys.argv[1:]))" % (OWN_COMMANDS,))


def cli_main(argv):
    """``loadshare.commands.cli.main(argv)`` with only the subcommands under test registered."""
    from unittest import mock

    import loadshare.commands.cli as cli

    own = {k: v for k, v in cli.COMMANDS.items() if k in OWN_COMMANDS}
    with mock.patch.dict(cli.COMMANDS, own, clear=True):
        return cli.main(argv)


def respell_csv(path, *, crlf=False, bom=False, blank_after=(), trailing=(), final_eol=True):
    """Rewrite a CSV log the way spreadsheets and some loggers write it:
    ``\\r\\n`` line ends, a UTF-8 byte-order mark, the lines ``blank_after[k]``
    (a text) inserted after data row ``k`` (``{k: text}``), the ``trailing``
    lines at the end, and no line end after the last line.  Returns the
    new line number of every data row (1-based, in the file as written)."""
    path = Path(path)
    lines = path.read_text().splitlines()
    first = next(i for i, ln in enumerate(lines) if ln.startswith("time_s"))
    out, where = [], []
    inserts = dict(blank_after) if blank_after else {}
    for i, ln in enumerate(lines):
        out.append(ln)
        if i > first:
            where.append(len(out))
            k = i - first - 1
            if k in inserts:
                out.extend(inserts[k].split("\n"))
    out.extend(trailing)
    eol = "\r\n" if crlf else "\n"
    text = eol.join(out) + (eol if final_eol else "")
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode())
    return where
