"""Recordings: the simulated passages on the time base of the DAQ modules.

A recording covers one passage (triggered logs) or several consecutive
ones (continuous logs).  On the recording's uniform clocks (``disp_rate_hz``
for the displacement and load modules, ``acc_rate_hz`` for the
accelerometers) the noise-free response of each passage is placed at its
own samples and the track is at rest in between.  Then, per channel and in
its base unit (mm, g, kN; :mod:`loadshare.synth.daq`):

* accelerometers: ``a exp(-d / d_a)`` [m/s^2] -> first-order high-pass ->
  g (standard gravity); displacement m -> mm; loads N -> kN;
* white noise of the channel's RMS, plus the drift of ``transducer_drift``
  effects (continued from recording to recording);
* the logger's raw values (volts, counts or physical), dropouts and time
  stamps (:mod:`loadshare.synth.daq`), one log per DAQ module.

Passage start times are multiples of ``clock_quantum(...)`` so that every
passage starts on a sample of both clocks.
"""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from loadshare.synth.daq import G0, dropout_mask, logged_values, output_unit, stamp_jitter, unit_factor
from loadshare.synth.effects import drift_signal
from loadshare.synth.sensors import highpass_first_order

MODULES = ("modA", "modB", "modC")


def clock_quantum(*rates_hz) -> float:
    """Shortest time [s] that is a whole number of steps of every rate."""
    q = None
    for r in rates_hz:
        f = Fraction(1.0 / r).limit_denominator(10 ** 7)
        q = f if q is None else Fraction(math.lcm(q.numerator, f.numerator), math.gcd(q.denominator, f.denominator))
    return float(q)


def quantise_time(t: float, quantum: float) -> float:
    """``t`` rounded to a multiple of ``quantum`` (rounded to 9 decimals for a clean decimal value)."""
    return round(round(t / quantum) * quantum, 9)


def recording_groups(n_passages: int, layout: str, per_log: int) -> list:
    """Passage indices of each recording."""
    if layout == "triggered":
        return [[k] for k in range(n_passages)]
    per = per_log or n_passages
    return [list(range(i, min(i + per, n_passages))) for i in range(0, n_passages, per)]


def _place(blocks, starts, n_total, n_cols):
    out = np.zeros((n_total, n_cols))
    for b, i0 in zip(blocks, starts):
        out[i0:i0 + b.shape[0]] = b
    return out


def record(cfg, chans, es, passages, pieces, group, index, rng_noise, rng_drift, rng_daq, drift_state,
           acc_att):
    """The logs of one recording.

    ``pieces[k]``: ``{"slow": (n_slow, n_slow_ch), "fast": (n_fast, n_acc)}``
    noise-free SI responses of passage ``k`` from its ``t_record_start_s``,
    columns in the order of the slow (displacement, load) and fast
    (acceleration) channels of ``chans``.  Returns a list of log dicts
    ``{"stem", "module", "passage", "passages", "t0_s", "dt_s", "n",
    "clock_offset_s", "channels": {name: raw}, "decimals": {name: int},
    "time_jitter_s": array or None, "raw_values", "unit": {name: unit}}``.
    """
    fs, fs_slow = cfg.acc_rate_hz, cfg.disp_rate_hz
    slow_ch = [c for c in chans if c.quantity != "acceleration"]
    fast_ch = [c for c in chans if c.quantity == "acceleration"]
    t_a = passages[group[0]]["t_record_start_s"]
    s_fast = [int(round((passages[k]["t_record_start_s"] - t_a) * fs)) for k in group]
    s_slow = [int(round((passages[k]["t_record_start_s"] - t_a) * fs_slow)) for k in group]
    n_fast = s_fast[-1] + pieces[group[-1]]["fast"].shape[0]
    n_slow = s_slow[-1] + pieces[group[-1]]["slow"].shape[0]
    fast = _place([pieces[k]["fast"] for k in group], s_fast, n_fast, len(fast_ch))
    slow = _place([pieces[k]["slow"] for k in group], s_slow, n_slow, len(slow_ch))
    t_fast = t_a + np.arange(n_fast) / fs
    t_slow = t_a + np.arange(n_slow) / fs_slow
    to_unit = {"displacement": 1e3, "acceleration": 1.0 / G0, "rail_seat_load": 1e-3}
    noise_sd = {"displacement": cfg.disp_noise_mm, "acceleration": cfg.acc_noise_g,
                "rail_seat_load": cfg.load_noise_kN}
    rng = rng_noise
    phys = {}
    for c in chans:
        if c.quantity == "acceleration":
            col = fast[:, fast_ch.index(c)] * acc_att
            x = highpass_first_order(col, cfg.acc_highpass_hz, fs) * to_unit[c.quantity]
            t = t_fast
        else:
            x = slow[:, slow_ch.index(c)] * to_unit[c.quantity]
            t = t_slow
        x = x + noise_sd[c.quantity] * rng.standard_normal(x.size)
        for (ch, rate, kind, ie, shape) in es.drifts:
            if ch == c.name:
                t0, w0 = drift_state.get((ch, ie), (0.0, 0.0))
                d = drift_signal(t, rate, kind, rng_drift, t0, w0, **shape)
                drift_state[(ch, ie)] = (float(t[-1]), float(d[-1]))
                x = x + d
        phys[c.name] = x
    del fast, slow
    triggered = cfg.log_layout == "triggered"
    names = [passages[k]["passage"] for k in group]
    logs = []
    for mod in MODULES:
        mchans = [c for c in chans if c.module == mod]
        if not mchans:
            continue
        stem = f"{names[0]}_{mod}" if triggered else f"log{index + 1:02d}_{mod}"
        is_fast = all(c.quantity == "acceleration" for c in mchans)
        rate = fs if is_fast else fs_slow
        n = n_fast if is_fast else n_slow
        off = es.log_offset(mod, stem)
        raw, dec, unit = {}, {}, {}
        for c in mchans:
            u = output_unit(c.quantity, cfg.disp_unit, cfg.acc_unit)
            integer = cfg.raw_values == "counts" or (cfg.raw_values == "physical" and u == "um")
            r = logged_values(phys[c.name], c.gain, c.offset, cfg.raw_values, unit_factor(c.quantity, u),
                              cfg.adc_bits, cfg.adc_range_V, integer=integer)
            if cfg.dropout_fraction > 0:
                r = np.where(dropout_mask(n, cfg.dropout_fraction, cfg.dropout_max_samples, rng_daq), np.nan, r)
            raw[c.name], dec[c.name], unit[c.name] = r, 0 if integer else 6, u
        logs.append({"stem": stem, "module": mod, "passage": names[0] if triggered else None, "passages": names,
                     "t0_s": t_a + off, "dt_s": 1.0 / rate, "n": n, "clock_offset_s": off, "channels": raw,
                     "decimals": dec, "unit": unit, "raw_values": cfg.raw_values,
                     "time_jitter_s": stamp_jitter(n, 1.0 / rate, cfg.time_jitter, rng_daq)})
    return logs
