"""Names, units and vocabularies of the canonical campaign file.

Everything a reader or writer of the campaign must agree on lives here, so
that the layout is stated once.  Units are SI: metres, seconds, newtons,
metres per second squared (``m s-2`` in CF/UDUNITS notation).
"""
from __future__ import annotations

CONVENTIONS = "CF-1.10"

#: group names
SENSORS = "sensors"
SIGNALS = "signals"
VEHICLES = "vehicles"
PASSAGES = "passages"
PROVENANCE = "provenance"
QUALITY = "quality"

#: measured quantity -> SI unit of its stored values
QUANTITY_UNITS = {
    "displacement": "m",
    "acceleration": "m s-2",
    "rail_seat_load": "N",
}

#: quantity -> words for ``long_name``
QUANTITY_WORDS = {
    "displacement": "vertical displacement (positive downward)",
    "acceleration": "vertical acceleration",
    "rail_seat_load": "rail-seat load",
}

#: CF standard names: CF has none for sleeper displacement, ballast
#: acceleration or rail-seat load, so only ``time`` carries one.
TIME_STANDARD_NAME = "time"

#: ``direction`` of a passage as CF flags (``flag_values`` in the variable's int8 type)
DIRECTION_FLAG_VALUES = (1, -1)
DIRECTION_FLAG_MEANINGS = "toward_increasing_x_m toward_decreasing_x_m"

SIDES = ("L", "C", "R")
SIDE_WORDS = {"L": "left rail seat", "C": "sleeper centre", "R": "right rail seat"}
STATUSES = ("ok", "dead")
PASSAGE_SOURCES = ("crew", "data")
#: kinds of /quality finding: ``unit_note`` a log's unit of a channel that converts to
#: the channel map's (or that is not known), ``unit_mismatch`` one that contradicts it
QUALITY_KINDS = ("dead", "gap", "file_gap", "ignored_channel", "unit_note", "unit_mismatch", "other")

#: root attributes every campaign carries
REQUIRED_ROOT_ATTRS = (
    "Conventions", "title", "campaign_id", "start_time", "track_sleeper_spacing_m",
    "manifest_json", "loadshare_version", "ingest_time", "history",
)

#: variables of /sensors (dimension ``channel``)
SENSOR_VARS = (
    "quantity", "units", "raw_unit", "sleeper", "x_m", "y_m", "side", "depth_m",
    "gain", "offset", "stream", "status", "missing_fraction",
)
SENSOR_TEXT_VARS = ("quantity", "units", "raw_unit", "sleeper", "side", "stream", "status")

VEHICLE_VARS = ("axle_positions_m", "n_axles", "axle_load", "front_overhang_m", "length_m")
PASSAGE_VARS = ("t_start_s", "t_end_s", "consist", "direction", "speed_kmh_crew", "speed_mps", "source")
PASSAGE_AXLE_VARS = ("axle_time_s", "axle_vehicle", "axle_offset_m")
PROVENANCE_VARS = ("path", "sha256", "size_bytes", "format")
QUALITY_VARS = ("channel", "stream", "kind", "t_start_s", "t_end_s", "detail")
#: optional in /quality (campaign files written before it lack it): the log file a finding comes from
QUALITY_OPTIONAL_VARS = ("file",)

#: signal variable attributes copied from /sensors
SIGNAL_ATTRS = ("units", "long_name", "quantity", "sleeper", "x_m", "y_m", "side", "depth_m", "source_files")

#: where a channel sits, as CF scalar coordinate variables (CF 1.10 section 5.7) of
#: its signal: ``<channel>_<key>`` named in the signal's ``coordinates`` attribute,
#: so a CF reader finds each sensor's place although a stream holds one variable
#: per channel.  ``depth_m`` is written only for sensors in the ballast.
CHANNEL_COORDS = ("x_m", "y_m", "depth_m", "sleeper", "side", "quantity")
CHANNEL_COORD_ATTRS = {
    "x_m": {"units": "m", "long_name": "sensor position along the track"},
    "y_m": {"units": "m", "long_name": "sensor lateral position from the track centre line (negative: left)"},
    "depth_m": {"units": "m", "positive": "down", "long_name": "sensor depth in the ballast below the sleeper bottom"},
    "sleeper": {"long_name": "label of the sleeper the sensor is on or under"},
    "side": {"long_name": "place on the sleeper: L left rail seat, C centre, R right rail seat"},
    "quantity": {"long_name": "measured quantity"},
}

#: long_names of the table variables (group -> variable -> words); builders and
#: :func:`data_schema.build.describe` give them to any variable that lacks one
TABLE_LONG_NAMES = {
    SENSORS: {
        "channel": "channel name in the logs", "quantity": "measured quantity", "units": "SI unit of the stored values",
        "raw_unit": "unit of the calibrated log values", "sleeper": "sleeper label",
        "side": "place on the sleeper: L left rail seat, C centre, R right rail seat",
        "gain": "calibration gain (physical = gain * raw + offset)", "stream": "signal group holding the channel",
        "status": "ok, or dead (all samples missing or constant)",
        "missing_fraction": "fraction of the stream's samples missing",
    },
    VEHICLES: {"vehicle": "vehicle type", "n_axles": "number of axles"},
    PASSAGES: {
        "passage": "passage identifier", "consist": "vehicle types in running order (NAME*N+...)",
        "direction": "direction of travel along x_m", "source": "who found the passage: crew or data",
        "status": "ok, or unexplained: the manifest's vehicles do not explain the axles found",
        "match_note": "why the passage is unexplained", "axle_vehicle": "vehicle type of the axle",
        "sleeper_label": "instrumented sleeper label", "t_start_s": "start of the window holding the train",
        "t_end_s": "end of the window holding the train", "speed_kmh_crew": "crew's nominal speed",
        "speed_mps": "speed found from the data",
    },
    PROVENANCE: {
        "source_file": "index of the source file", "path": "path relative to the campaign folder",
        "sha256": "SHA-256 digest of the file's bytes", "size_bytes": "file size", "format": "file format",
    },
    QUALITY: {
        "finding": "index of the finding", "channel": "channel of the finding (empty: the whole stream)",
        "stream": "signal group of the finding", "kind": "kind of finding", "detail": "what was found",
        "file": "log file of the finding, relative to the campaign folder",
        "t_start_s": "start of the finding's time span", "t_end_s": "end of the finding's time span",
    },
}

#: ``references`` of a campaign whose manifest names none: where its layout is described
REFERENCES = ("Field campaign format, version 1 (the raw logs); canonical campaign layout: "
              "loadshare docs/architecture.md, section 'The canonical campaign'")

#: root attributes CF recommends (section 2.6.2); written by the ingest, not required of older files
RECOMMENDED_ROOT_ATTRS = ("institution", "source", "references", "history")


def time_units(start_time: str) -> str:
    """CF units of the time coordinate: seconds since the campaign start."""
    return f"seconds since {start_time}"


def channel_coord_name(channel: str, key: str) -> str:
    """Name of the scalar coordinate ``key`` (one of :data:`CHANNEL_COORDS`) of ``channel``."""
    return f"{channel}_{key}"


def long_name(channel: str, quantity: str, sleeper: str, side: str, depth_m: float | None = None) -> str:
    """Readable ``long_name`` of a channel, e.g. ``vertical displacement ... sleeper 4``.

    A sensor with a depth sits in the ballast under the sleeper, not on it:
    ``vertical acceleration in the ballast 0.2 m below the centre of sleeper 4 (ACC4)``.
    """
    words = QUANTITY_WORDS.get(quantity, quantity)
    where = SIDE_WORDS.get(side, side)
    if depth_m is not None and depth_m == depth_m:  # NaN: on the sleeper
        under = {"C": "centre"}.get(side, where)
        return f"{words} in the ballast {depth_m:g} m below the {under} of sleeper {sleeper} ({channel})"
    return f"{words} of sleeper {sleeper}, {where} ({channel})"


def stream_name(rate_hz: float, taken) -> str:
    """Group name of a stream from its sample rate, unique among ``taken``.

    ``2000 Hz -> "rate_2000hz"``; a second stream at the same rate gets
    ``"rate_2000hz_2"``.  Dots are avoided (``1666.67 -> 1666p67``) so the
    name is a plain identifier.
    """
    text = f"{rate_hz:.6g}".replace(".", "p").replace("+", "")
    base = f"rate_{text}hz"
    name, k = base, 2
    while name in taken:
        name = f"{base}_{k}"
        k += 1
    return name
