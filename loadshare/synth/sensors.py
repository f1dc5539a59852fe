"""Instrumentation of the synthetic site and the data-acquisition chain.

Layout (as in the paper): seven sleepers labelled ``"1"`` … ``"7"``, sleeper
``k`` at ``x = -(k-1) s`` (``s`` the sleeper spacing), i.e. labels increase
against the direction of travel of positive-direction trains.

* displacement transducers ``<P>DL k``, ``<P>DC k``, ``<P>DR k`` on every
  sleeper at ``y = -0.75, 0, +0.75`` m (positive downward, mm), ``P`` the
  section prefix (``C`` clean, ``S`` sandy);
* rail-seat load channels ``<P>PL4``, ``<P>PR4`` on sleeper 4 (kN, the
  railpad force ``k_p (w_rail - w_seat) + c_p d/dt(...)``);
* ballast accelerometers ``<P>BA4L``, ``<P>BA4R`` under the rail seats of
  sleeper 4 at ``depth_m`` below its bottom (g).

Three DAQ modules, one log file each per passage: ``modA`` displacement of
sleepers 1–4 and the loads, ``modB`` displacement of sleepers 5–7 (both at
``disp_rate_hz``), ``modC`` the accelerometers (``acc_rate_hz``).

Ballast acceleration rule: the accelerometer at depth ``d`` under the point
``y`` of a sleeper reads the vertical acceleration of the sleeper bottom
there, ``a = z'' + y phi''``, attenuated as ``a exp(-d / d_a)`` with the
e-folding depth ``d_a`` (``acc_attenuation_depth_m``, default 0.35 m, the
ballast depth), then the sensor's first-order high-pass (0.35 Hz).

Chain per channel: physical value + white noise (+ drift) -> raw volts
``raw = (phys - offset) / gain`` -> ADC quantisation (``adc_bits`` over
``±adc_range_V``).  ``gain`` and ``offset`` (sensors.csv) are drawn per
channel around the nominal sensitivities: displacement 0.5 mm/V (LVDT,
±5 mm on ±10 V), acceleration 1/0.501 g/V (501 mV/g), load
25 kN/V.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SIDES = ("L", "C", "R")
SIDE_Y = {"L": -0.75, "C": 0.0, "R": 0.75}
N_INSTRUMENTED = 7


@dataclass
class Channel:
    name: str
    quantity: str  # displacement | acceleration | rail_seat_load
    unit: str  # mm | g | kN
    sleeper: str
    x_m: float
    y_m: float
    side: str
    depth_m: float
    module: str
    gain: float = 1.0
    offset: float = 0.0


def label_x(label: str, spacing: float) -> float:
    """Track position [m] of a sleeper label: ``"k"`` -> ``-(k-1) s``, ``"k'"`` -> ``+(k-1) s``."""
    text = str(label).strip()
    mirrored = text.endswith("'")
    k = int(text[:-1] if mirrored else text)
    return (k - 1) * spacing if mirrored else -(k - 1) * spacing


def default_channels(prefix: str, spacing: float, acc_depth_m: float, rng: np.random.Generator):
    """The default channel list with drawn calibrations (gain, offset)."""
    chans = []
    for k in range(1, N_INSTRUMENTED + 1):
        mod = "modA" if k <= 4 else "modB"
        for side in SIDES:
            chans.append(Channel(f"{prefix}D{side}{k}", "displacement", "mm", str(k), label_x(str(k), spacing),
                                 SIDE_Y[side], side, np.nan, mod))
    for side in ("L", "R"):
        chans.append(Channel(f"{prefix}P{side}4", "rail_seat_load", "kN", "4", label_x("4", spacing), SIDE_Y[side],
                             side, np.nan, "modA"))
    for side in ("L", "R"):
        chans.append(Channel(f"{prefix}BA4{side}", "acceleration", "g", "4", label_x("4", spacing), SIDE_Y[side],
                             side, float(acc_depth_m), "modC"))
    nominal = {"displacement": 0.5, "acceleration": 1.0 / 0.501, "rail_seat_load": 25.0}
    for c in chans:
        g0 = nominal[c.quantity]
        c.gain = float(np.round(g0 * (1.0 + 0.03 * rng.standard_normal()), 6))
        # a raw zero level of some tenths of a volt, cancelled by the offset
        c.offset = float(np.round(-c.gain * rng.uniform(-0.5, 0.5), 6))
    return chans


def highpass_first_order(x: np.ndarray, fc: float, fs: float) -> np.ndarray:
    """First-order (RC) high-pass at ``fc`` [Hz], bilinear transform with the
    cutoff prewarped, zero initial state: H(z) = (1 - z^-1) / ((1 + k) + (k - 1) z^-1),
    k = tan(pi fc / fs)."""
    from scipy.signal import butter, sosfilt
    if fc <= 0:
        return x
    return sosfilt(butter(1, fc, btype="highpass", fs=fs, output="sos"), x)


def to_raw(phys: np.ndarray, gain: float, offset: float, bits: int, vrange: float) -> np.ndarray:
    """Physical value -> raw volts, quantised to ``bits`` over ``±vrange``."""
    raw = (phys - offset) / gain
    if bits and bits > 0:
        lsb = 2.0 * vrange / 2 ** bits
        raw = np.clip(np.round(raw / lsb) * lsb, -vrange, vrange - lsb)
    return raw
