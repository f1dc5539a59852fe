"""The displacement logs' clocks referred to the rail-seat load clock.

The loop fits each passage's axle times from the displacement logs and
carries a nuisance time shift per passage, so a clock offset between
displacement logs is seen only relative to the others (:class:`effects.
TimeOffset`).  A campaign that also logs rail-seat loads has a clock of
another kind: the pad force at a rail seat is the support reaction,
``R_k(t) = k w_k(t)`` for the linear support, so the load channel at
Sleeper k has the time history of that sleeper's modelled deflection.
Its delay ``s`` against the model is fitted per passage and channel by
Gauss-Newton on

    q(t) = a + b m_k(t - s)                                      [N]

with ``m_k`` the fitted model's displacement of Sleeper k on the passage's
time base [m] without its support damping (``a`` the channel's zero,
``b`` > 0 the reaction per metre [N/m]).  Without damping because the
load cell weighs the force, and the force leads the displacement: a
sleeper on a spring ``k_b`` and dashpot ``c_b`` moves as ``k_b w + c_b w' =
R``, so ``w(t) ~ R(t - c_b / k_b) / k_b`` at the few hertz of a passage.
The displacement channels that carry no fitted offset follow the damped
model as ``m(t - tau_p)`` (the passage's timing shift), so the load clock runs
``r = median_p (s_p - tau_p)`` [s] behind them, and a displacement file
whose channels the loop shifted by ``delta_f`` is

    offset_f = delta_f - r                                          [s]

behind the rail-seat load clock (``logged = reference + offset_f``, the
truth's convention).  The uncertainty is the spread of the per-passage
``s_p - tau_p`` over the square root of their count (a median's standard
error taken as a mean's, 1.25x too small for normal scatter: stated, not
hidden).  The damping time ``c_b / k_b`` and a clock offset are the same
delay at these frequencies, and the loop's damping comes from the
displacements alone, where a delay is absorbed by the timing shifts: the
reference is only as good as that damping.  A true damping time ``D``
against the modelled ``D_m`` (the damped model's delay against the
undamped one) shifts every ``offset_f`` by ``D - D_m``; with ``0 <= D <=
DAMPING_TIME_BOUND_S`` the true offset lies in

    [offset_f - (D_max - D_m) - 3 se, offset_f + D_m + 3 se]         [s]

which the result gives as ``range_ms``; a file is ``significant`` when the
range excludes zero.  Accelerometers are not used as the reference:
their high-pass filter and the impacts shift the phase of what the
quasi-static model predicts.  They are referred to it: one logged with
the rail-seat load is on the reference clock, one logged with
displacement transducers carries their files' offset and range.  One on a
clock of its own is fitted below 20 Hz, where the passage's acceleration
is the quasi-static sleeper's, with its chain's high-pass in the model
(:func:`acceleration_delay`), less the passage's timing shift and the
load clock's ``r``; its range adds its own scatter (3 standard errors) to
the load clock's.

Units: seconds inside, milliseconds in the returned dict (``_ms``).
"""
from __future__ import annotations

import numpy as np

#: the largest delay of a load channel searched for [s]
MAX_DELAY_S = 0.1
#: the largest support damping time c_b / k_b assumed for a ballasted track [s]:
#: ~80 kN s/m per sleeper half on 40 MN/m, a soft bed with high damping
DAMPING_TIME_BOUND_S = 2.0e-3
#: first-order high-pass corners [Hz] an accelerometer chain is tried with (0: none)
HIGH_PASS_CORNERS_HZ = (0.0, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)


def load_delay(t, q, m, s0=0.0, iterations=8):
    """Delay ``s`` [s] of ``q(t) ~ a + b m(t - s)`` by Gauss-Newton from
    ``s0``; returns ``(s, b, sigma_s)`` or None when the fit has no support
    (too few samples, ``b <= 0``, a delay beyond :data:`MAX_DELAY_S`)."""
    fit = _delay_fit(t, q, m, s0, iterations, signed=False)
    return None if fit is None else fit[:3]


def _delay_fit(t, q, m, s0, iterations, signed):
    """:func:`load_delay`'s Gauss-Newton, with ``b`` of either sign when
    ``signed``; returns ``(s, b, sigma_s, rss)`` or None."""
    ok0 = np.isfinite(q) & np.isfinite(m)
    if ok0.sum() < 20 or np.ptp(m[ok0]) <= 0:
        return None
    s = float(s0)
    for _ in range(iterations):
        ms = np.interp(t - s, t, m)
        dms = np.gradient(ms, t)
        ok = ok0 & (t - s >= t[0]) & (t - s <= t[-1])
        X = np.column_stack([np.ones(ok.sum()), ms[ok]])
        coef, *_ = np.linalg.lstsq(X, q[ok], rcond=None)
        a, b = coef
        if not (b > 0 or (signed and b < 0)):
            return None
        r = q[ok] - a - b * ms[ok]
        # q(t) ~ a + b m(t - s0) - b (s - s0) m'(t - s0)
        g = -b * dms[ok]
        den = float(g @ g)
        if den <= 0:
            return None
        ds = float(r @ g) / den
        s += ds
        if abs(s) > MAX_DELAY_S:
            return None
        if abs(ds) < 1e-7:
            break
    sigma = float(np.std(r) / np.sqrt(den)) if den > 0 else np.inf
    return s, float(b), sigma, float(r @ r)


def refer_clocks(model, theta, effects, passages) -> dict | None:
    """The displacement log files' offsets against the rail-seat load clock
    (see the module docstring), or None when the campaign logs no rail-seat
    load at an instrumented sleeper."""
    data = model.data
    chans = data.clock_channels
    if not chans or not passages or passages[0].clock_y is None:
        return None
    Wd, _ = model.sleeper_response(theta, effects, passages)
    undamped = np.array(theta, float)
    undamped[2] = 0.0
    for e, sl in zip(effects, model.layout(effects)):
        if e.stage == "damping":
            undamped[sl] = 0.0
    Ws, _ = model.sleeper_response(undamped, effects, passages)
    Y = model.predict(theta, effects, passages)
    R = [p.y - m for p, m in zip(passages, Y)]
    zero = model._offsets(R)
    streams = {}
    for _, _, st in chans:
        streams[st] = streams.get(st, 0) + 1
    ref_stream = max(streams, key=lambda st: (streams[st], st))
    lags, damp, per_passage = [], [], []
    taus = []
    for p, W, Wdp, m, r in zip(passages, Ws, Wd, Y, R):
        tau, _ = model.timing_shift(p, m, r - zero[None, :])
        taus.append(tau)
        row = {"passage": p.name, "timing_shift_ms": 1e3 * tau, "channels": {}}
        for ci, (name, label, st) in enumerate(chans):
            if st != ref_stream:
                continue
            k = model.sleeper_index(label)
            fit = load_delay(p.t, p.clock_y[:, ci], W[:, k])
            if fit is None:
                continue
            lag_damping = load_delay(p.t, Wdp[:, k], W[:, k])
            damp.append(abs(lag_damping[0]) if lag_damping else 0.0)
            s, _, sigma = fit
            row["channels"][name] = {"delay_ms": 1e3 * s, "sigma_ms": 1e3 * sigma}
            lags.append(s - tau)
        per_passage.append(row)
    if not lags:
        return None
    lags = np.asarray(lags)
    r = float(np.median(lags))
    se = float(np.std(lags, ddof=1) / np.sqrt(lags.size)) if lags.size > 1 else float("nan")
    d_m = float(np.median(damp))
    lo_pad = max(DAMPING_TIME_BOUND_S - d_m, 0.0) + 3 * (se if np.isfinite(se) else np.inf)
    hi_pad = d_m + 3 * (se if np.isfinite(se) else np.inf)
    shifts, stream_of = {}, {}
    for p in passages:
        total = model.channel_shift(theta, effects, p)
        for c, f in enumerate(p.files):
            shifts.setdefault(f, []).append(float(total[c]))
            stream_of[f] = data.channels[c].stream
    files = []
    for f, vals in sorted(shifts.items()):
        delta = float(np.median(vals))
        off = delta - r
        files.append({"file": f, "stream": stream_of[f], "fitted_offset_ms": 1e3 * delta, "offset_ms": 1e3 * off,
                      "range_ms": [1e3 * (off - lo_pad), 1e3 * (off + hi_pad)],
                      "significant": bool(off - lo_pad > 0 or off + hi_pad < 0)})
    accelerometers = []
    for ai, (name, st, label) in enumerate(data.accelerometers):
        on = [f for f in files if f["stream"] == st]
        row = {"channel": name, "stream": st}
        if st == ref_stream:
            row.update(offset_ms=0.0, range_ms=[0.0, 0.0], how="logged with the rail-seat load")
        elif on:
            off, span = combined_offset(on)
            row.update(offset_ms=off, range_ms=span, how="logged with displacement transducers")
        else:
            row.update(_accelerometer_clock(model, passages, Wd, taus, ai, label, r, lo_pad, hi_pad))
        accelerometers.append(row)
    ref_names = [n for n, _, st in chans if st == ref_stream]
    ref_files = sorted({f for p in passages for f, (_, _, st) in zip(p.clock_files, chans) if st == ref_stream})
    return {"reference": {"quantity": "rail_seat_load", "stream": ref_stream, "channels": ref_names,
                          "files": ref_files},
            "reference_delay_ms": 1e3 * r, "reference_delay_sigma_ms": 1e3 * se,
            "damping_delay_ms": 1e3 * d_m, "damping_bound_ms": 1e3 * DAMPING_TIME_BOUND_S,
            "n_delays": int(lags.size),
            "files": files, "accelerometers": accelerometers, "per_passage": per_passage,
            "convention": "logged time of the displacement file = rail-seat load clock + offset_ms"}


def _butter(t, y, fc, kind):
    """Zero-phase 2nd-order Butterworth of a uniformly sampled ``y``."""
    from scipy.signal import butter, sosfiltfilt

    fs = 1.0 / float(np.median(np.diff(t)))
    return sosfiltfilt(butter(2, fc, btype=kind, fs=fs, output="sos"), y)


def acceleration_delay(t, a, w, *, band_hz=(0.0, 20.0), corners_hz=HIGH_PASS_CORNERS_HZ, iterations=8):
    """Delay ``s`` [s] of an accelerometer against the model: ``a(t) ~ a0 +
    b H_fc[w''](t - s)`` in the band ``band_hz`` (both zero-phase
    band-limited, so the band adds no delay), ``w`` the model's sleeper
    displacement [m] (``b`` of either sign: the ballast moves with the
    sleeper, downward positive against an upward accelerometer).  ``H_fc``
    is a first-order high-pass (causal, the sensor chain's own kind) of
    corner ``fc`` from ``corners_hz`` (0: none), the one that fits best:
    at ``f`` it leads by ``atan(fc / f) / (2 pi f)`` [s], a delay that
    depends on the frequency, so it is told from a clock offset by the
    passage's spread of frequencies.  Returns ``(s, b, sigma_s, fc)`` or
    None."""
    from scipy.signal import lfilter

    ok = np.isfinite(a) & np.isfinite(w)
    lo, hi = np.argmax(ok), len(ok) - np.argmax(ok[::-1])
    if ok.sum() < 50 or not np.all(ok[lo:hi]):
        return None
    t, a, w = t[lo:hi], a[lo:hi], w[lo:hi]
    fs = 1.0 / float(np.median(np.diff(t)))
    top = min(band_hz[1], 0.4 * fs)
    acc = np.gradient(np.gradient(w, t), t)
    af = _butter(t, a - np.mean(a), top, "lowpass")
    best = None
    for fc in corners_hz:
        m = acc
        if fc > 0:
            # first-order high-pass, bilinear: y' + 2 pi fc y = x'
            k = np.tan(np.pi * fc / fs)
            m = lfilter([1.0 / (1 + k), -1.0 / (1 + k)], [1.0, (k - 1) / (1 + k)], acc)
        fit = _delay_fit(t, af, _butter(t, m, top, "lowpass"), 0.0, iterations, signed=True)
        if fit is not None and (best is None or fit[3] < best[4]):
            best = (*fit[:3], float(fc), fit[3])
    return None if best is None else best[:4]


def _accelerometer_clock(model, passages, Wd, taus, ai, label, r, lo_pad, hi_pad) -> dict:
    """An accelerometer on a clock of its own against the rail-seat load
    clock: per passage its delay against the damped model (the ballast
    moves with the sleeper the displacement transducers see), less the
    passage's timing shift ``taus``, less the load clock's ``r``."""
    if label is None:
        return {"offset_ms": None, "range_ms": None, "how": "not referred: at no instrumented sleeper"}
    k = model.sleeper_index(label)
    lags, corners = [], []
    for p, W, tau in zip(passages, Wd, taus):
        if p.acc_y is None:
            continue
        fit = acceleration_delay(p.t, p.acc_y[:, ai], W[:, k])
        if fit is not None:
            lags.append(fit[0] - tau)
            corners.append(fit[3])
    if len(lags) < 2:
        return {"offset_ms": None, "range_ms": None, "how": "not referred: no passage fits"}
    lags = np.asarray(lags)
    off = float(np.median(lags)) - r
    se = float(np.std(lags, ddof=1) / np.sqrt(lags.size))
    span = [off - lo_pad - 3 * se, off + hi_pad + 3 * se]
    return {"offset_ms": 1e3 * off, "range_ms": [1e3 * v for v in span],
            "significant": bool(span[0] > 0 or span[1] < 0),
            "high_pass_hz": float(np.median(corners)), "n_passages": int(lags.size),
            "how": "its own clock: a(t) ~ a0 + b H_fc[w''](t - s) against the model's sleeper, "
                   "below 20 Hz, the high-pass corner fc fitted"}


def combined_offset(files) -> tuple[float, list]:
    """One statement for files that share a clock: their median
    ``offset_ms`` and the union of their ``range_ms``."""
    return (float(np.median([f["offset_ms"] for f in files])),
            [min(f["range_ms"][0] for f in files), max(f["range_ms"][1] for f in files)])


def referred_time_offset(where: dict, offset_ms: float, clocks: dict | None) -> dict | None:
    """An accepted ``time_offset`` re-expressed on the rail-seat load clock.

    With two displacement clocks, shifting one by ``+delta`` and the other
    by ``-delta`` are the same fit (the passages' timing shifts take the
    common part), so the loop's choice between them is arbitrary.  The load
    clock decides it: when every file the accepted offset shifts agrees
    with the load clock (its range holds zero) and every other displacement
    file is off it, the offset belongs to those others, and they make one
    stream or one file.  Returns ``{"where", "offset_ms", "against_ms",
    "range_ms"}`` of that statement: the same fit's offset with its sign
    turned (exact for two clocks, and sharper than the load clock, which
    carries the damping's uncertainty), their median offset against the
    load clock and the union of their ranges; None when the clocks do not
    decide it."""
    if not clocks or not clocks.get("files"):
        return None
    files = clocks["files"]
    shifted = [f for f in files if f["file"] == where.get("file") or
               ("stream" in where and f["stream"] == where["stream"])]
    others = [f for f in files if f not in shifted]
    if not shifted or not others:
        return None
    if any(f["significant"] for f in shifted) or not all(f["significant"] for f in others):
        return None
    if any(np.sign(f["offset_ms"]) != -np.sign(offset_ms) for f in others):
        return None
    streams = {f["stream"] for f in others}
    if len(others) == 1:
        new = {"file": others[0]["file"]}
    elif len(streams) == 1:
        new = {"stream": streams.pop()}
    else:
        return None
    against, span = combined_offset(others)
    return {"where": new, "offset_ms": -float(offset_ms), "against_ms": against, "range_ms": span}
