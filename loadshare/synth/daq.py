"""What a logger writes: raw value kinds, units, inverted transducers, time
stamps with jitter and empty-cell dropouts.

The sensor chain of :mod:`loadshare.synth.sensors` gives each channel's
physical value ``p`` in its *base unit* (displacement mm, acceleration g,
rail-seat load kN) and the transducer's transfer ``volts = (p - o) / g``
(``g`` the gain in base unit per volt, negative for a transducer mounted
upside down, ``o`` the offset).  The ADC quantises the volts to
``lsb = 2 V_range / 2^bits``.  The logger then writes one of (``f`` the
factor from the base unit to the written unit: 1000 for um, 9.80665 m/s^2
per g, else 1):

==========  ======================================  ======================
raw_values  written value ``r``                     sensors.csv
==========  ======================================  ======================
volts       ``volts``                               ``gain = f g``,
                                                    ``offset = f o``
counts      ``volts / lsb`` (integer ADC code)      ``gain = f g lsb``,
                                                    ``offset = f o``
physical    ``sign(g) f (g volts + o)`` (the        ``gain = sign(g)``,
            logger's own scaling; integer for um)   ``offset = 0``
==========  ======================================  ======================

so that ``f p = gain r + offset`` up to the quantisation in every case.
The unit g is standard gravity, 9.80665 m/s^2.

Time stamps: the ADC samples on a uniform clock ``t_i = t_0 + i dt``; the
time column of a CSV log is stamped with ``t_i + e_i``, ``e_i`` uniform in
``[-j dt, j dt]`` (``j = time_jitter``), so each step is off ``dt`` by at
most ``2 j dt``.  Dropouts: bursts of 1..``max_len`` consecutive samples of
one channel are lost (empty cells) until the fraction ``dropout_fraction``
of the cells is reached.
"""
from __future__ import annotations

import fnmatch

import numpy as np

from loadshare.synth.sensors import to_raw

#: standard gravity [m/s^2]: the unit g
G0 = 9.80665


def unit_factor(quantity: str, unit: str) -> float:
    """Factor from the base unit of ``quantity`` (mm, g, kN) to ``unit``."""
    table = {("displacement", "mm"): 1.0, ("displacement", "um"): 1e3, ("acceleration", "g"): 1.0,
             ("acceleration", "m/s2"): G0, ("rail_seat_load", "kN"): 1.0}
    try:
        return table[(quantity, unit)]
    except KeyError:
        raise ValueError(f"no unit {unit!r} for {quantity}") from None


def output_unit(quantity: str, disp_unit: str, acc_unit: str) -> str:
    return {"displacement": disp_unit, "acceleration": acc_unit, "rail_seat_load": "kN"}[quantity]


def is_inverted(name: str, patterns) -> bool:
    """Whether channel ``name`` matches one of the ``fnmatch`` patterns."""
    return any(fnmatch.fnmatchcase(name, p) for p in patterns)


def invert(channel) -> None:
    """Turn a transducer upside down: ``g -> -g``, ``o -> -o`` (same raw zero level ``-o / g``)."""
    channel.gain = -channel.gain
    channel.offset = -channel.offset


def lsb_volts(bits: int, vrange: float) -> float:
    return 2.0 * vrange / 2 ** bits


def written_calibration(gain: float, offset: float, kind: str, factor: float, bits: int, vrange: float):
    """``(gain, offset)`` of sensors.csv for a transducer of ``gain``/``offset``
    (base unit per volt) written as ``kind`` in a unit ``factor`` times the base unit."""
    if kind == "volts":
        return factor * gain, factor * offset
    if kind == "counts":
        return factor * gain * lsb_volts(bits, vrange), factor * offset
    if kind == "physical":
        return float(np.sign(gain)), 0.0
    raise ValueError(f"unknown raw value kind {kind!r}")


def logged_values(phys, gain: float, offset: float, kind: str, factor: float, bits: int, vrange: float,
                  integer: bool = False) -> np.ndarray:
    """Raw values written for the physical signal ``phys`` [base unit] (see the module doc).

    ``integer`` rounds physical values to whole units (a logger exporting
    integer micrometres)."""
    volts = to_raw(np.asarray(phys, dtype=float), gain, offset, bits, vrange)
    if kind == "volts":
        return volts
    if kind == "counts":
        return np.round(volts / lsb_volts(bits, vrange))
    if kind == "physical":
        r = np.sign(gain) * factor * (gain * volts + offset)
        return np.round(r) if integer else r
    raise ValueError(f"unknown raw value kind {kind!r}")


def stamp_jitter(n: int, dt: float, fraction: float, rng: np.random.Generator):
    """Deviations [s] of ``n`` time stamps from the uniform clock, or ``None``."""
    if fraction <= 0.0 or n == 0:
        return None
    return rng.uniform(-fraction * dt, fraction * dt, n)


def dropout_mask(n: int, fraction: float, max_len: int, rng: np.random.Generator) -> np.ndarray:
    """Boolean mask of lost samples: bursts of 1..``max_len`` samples covering about ``fraction`` of ``n``."""
    mask = np.zeros(n, dtype=bool)
    if fraction <= 0.0 or n == 0:
        return mask
    n_bursts = int(round(fraction * n / (0.5 * (1 + max_len))))
    starts = rng.integers(0, n, n_bursts)
    lengths = rng.integers(1, max_len + 1, n_bursts)
    for s, ln in zip(starts, lengths):
        mask[s:s + ln] = True
    return mask
