"""The unit a log file gives a channel (TDMS ``unit_string``) against the
channel map's (sensors.csv ``unit``).

sensors.csv is authoritative for the values: SI value
``= f_unit * (gain * raw + offset)`` with ``f_unit`` of its ``unit``
(:data:`loadshare.ingest.manifest.UNITS`).  The log's unit describes ``raw``, the
stored numbers, so the two are compared through the calibration:

* the same physical dimension (``m`` in the log, ``mm`` in sensors.csv):
  they convert into each other, by a factor ``r = f_log / f_unit``.  Equal
  units (``um`` and ``µm``) say nothing.  Otherwise it is *noted*
  (``unit_note``): either the gain is that factor (``raw`` in m, gain 1000,
  values in mm: consistent), or the values are taken in sensors.csv's unit
  and the note says by how much the log's label would change them.
* a transducer's output (volts, milliamperes, ADC counts): ``raw`` is a
  signal that the gain and offset calibrate (mm per V, say).  With a
  calibration declared that is the ordinary measurement chain; with none
  (gain 1, offset 0) a raw voltage would be read as millimetres: a
  contradiction (``unit_mismatch``).
* another physical dimension (``g`` in the log, ``mm`` in sensors.csv): a
  contradiction (``unit_mismatch``), whatever the gain: no number converts
  an acceleration into a displacement.  A swapped channel map is the usual
  cause.
* a unit string this table does not know: noted, the values taken as
  sensors.csv declares.
"""
from __future__ import annotations

import math

from loadshare.ingest.manifest import G0, UNITS

#: the physical dimension of each quantity of sensors.csv
DIMENSION = {"displacement": "length", "acceleration": "acceleration", "rail_seat_load": "force"}

#: dimensions whose numbers a gain calibrates into any quantity (a transducer's output)
SIGNAL_DIMENSIONS = ("voltage", "current", "count")

_INCH = 0.0254
_LBF = 4.4482216152605  # N (international avoirdupois pound x standard gravity)

#: unit string as a logger writes it -> (dimension, factor to SI; None for signal units)
LOG_UNITS = {
    "m": ("length", 1.0), "cm": ("length", 1e-2), "mm": ("length", 1e-3),
    "um": ("length", 1e-6), "µm": ("length", 1e-6), "μm": ("length", 1e-6),
    "in": ("length", _INCH), "inch": ("length", _INCH),
    "m/s2": ("acceleration", 1.0), "m/s^2": ("acceleration", 1.0), "m/s²": ("acceleration", 1.0),
    "m s-2": ("acceleration", 1.0), "m·s-2": ("acceleration", 1.0), "m.s-2": ("acceleration", 1.0),
    "mm/s2": ("acceleration", 1e-3), "mm/s^2": ("acceleration", 1e-3), "mm/s²": ("acceleration", 1e-3),
    "g": ("acceleration", G0), "gn": ("acceleration", G0),
    "N": ("force", 1.0), "kN": ("force", 1e3), "MN": ("force", 1e6), "lbf": ("force", _LBF),
    "kgf": ("force", G0),
    "m/s": ("velocity", 1.0), "mm/s": ("velocity", 1e-3), "in/s": ("velocity", _INCH),
    "Pa": ("pressure", 1.0), "kPa": ("pressure", 1e3), "MPa": ("pressure", 1e6), "bar": ("pressure", 1e5),
    "psi": ("pressure", _LBF / _INCH ** 2),
    "strain": ("strain", 1.0), "µε": ("strain", 1e-6), "με": ("strain", 1e-6), "ue": ("strain", 1e-6),
    "°C": ("temperature", None), "degC": ("temperature", None), "K": ("temperature", None),
    "V": ("voltage", None), "mV": ("voltage", None), "uV": ("voltage", None), "µV": ("voltage", None),
    "Volts": ("voltage", None), "volts": ("voltage", None),
    "A": ("current", None), "mA": ("current", None),
    "counts": ("count", None), "count": ("count", None), "cnt": ("count", None),
}


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9)


def compare(log_unit, sensor):
    """``(kind, detail)`` for the log's unit of ``sensor``'s channel, or None
    when there is nothing to say (no unit, the same unit, or a signal unit
    that the declared gain and offset calibrate).  ``kind`` is
    ``"unit_note"`` or ``"unit_mismatch"`` (see the module's rules)."""
    if log_unit is None:
        return None
    u = str(log_unit).strip()
    if not u:
        return None  # NI's default for a channel without a unit
    d = sensor.unit
    dim_d = DIMENSION[sensor.quantity]
    known = LOG_UNITS.get(u)
    if known is None:
        return ("unit_note", f"the log's unit_string {u!r} is not a unit loadshare knows; values are taken in "
                             f"{d} as sensors.csv declares")
    dim_u, f_u = known
    if dim_u == dim_d:
        r = f_u / UNITS[d][1]
        if _same(r, 1.0):
            return None
        if _same(sensor.gain, r):
            return ("unit_note", f"the log's unit_string {u!r} converts to sensors.csv's {d!r} by the declared "
                                 f"gain {sensor.gain:g}")
        return ("unit_note", f"the log's unit_string {u!r} is a {dim_d} unit like sensors.csv's {d!r} but {r:g} "
                             f"times it; values are taken in {d} as sensors.csv declares (gain {sensor.gain:g})")
    if dim_u in SIGNAL_DIMENSIONS:
        if sensor.gain != 1.0 or sensor.offset != 0.0:
            return None  # e.g. volts calibrated to mm by the gain (mm/V): the measurement chain
        return ("unit_mismatch", f"the log's unit_string {u!r} ({dim_u}) contradicts sensors.csv's {d!r} "
                                 f"({dim_d}): no gain or offset is declared to calibrate it")
    return ("unit_mismatch", f"the log's unit_string {u!r} ({dim_u}) contradicts sensors.csv's {d!r} ({dim_d})")
