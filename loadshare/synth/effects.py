"""Effects that real campaigns contain, switched on by name with parameters.

Each effect is a dict ``{"effect": NAME, ...}``; names are shared with the
residual loop.  Sleepers are given by label (``"3"`` at ``x = -2 s``,
``"2'"`` at ``x = +s``; any label on the simulated track is allowed).

==================  ========================================================
effect              parameters (defaults)
==================  ========================================================
voided_sleeper      ``sleeper``, ``gap_mm``, ``side`` ("both"|"L"|"R"): the
                    half hangs, its ballast force is 0 until the sleeper has
                    moved down by the gap, then ``k0 (w - gap) + c0 w'``
support_stiffness   ballast stiffness factor: ``sleeper`` + ``factor``, or
                    ``factors`` {label: factor}, or ``profile="linear"``
                    (``gradient_per_m``: factor ``1 + g (x - x_ref_m)``,
                    ``x_ref_m`` -1.8) or ``profile="sinusoidal"``
                    (``amplitude``, ``wavelength_m``, ``phase_deg``: factor
                    ``1 + A sin(2 pi x / L + phase)``); ``side`` optional
nonlinear_support   stiffening ballast ``R = k0 w (1 + (w / w_ref)^n)`` for
                    ``w > 0`` (linear for ``w <= 0``): ``w_ref_mm``, ``n``
                    (2), ``sleepers`` (labels; default the instrumented
                    sleepers and two more on each side)
support_damping     ballast damping ``c -> factor c + extra_Ns_per_m``:
                    ``factor`` (1), ``extra_Ns_per_m`` (0), ``sleeper``
                    (default all)
transducer_drift    ``channel``, ``rate_mm_per_s`` or ``rate_mm_per_h``
                    (displacement channels) or ``rate_per_s`` (in the
                    generator's base unit: g or kN, whatever the written
                    unit);
                    ``kind`` "linear" (``rate t``, t since campaign start),
                    "random_walk" (Wiener process, RMS ``rate sqrt(t/1 s)``)
                    "cycle" (a temperature cycle, ``rate P / (2 pi)
                    sin(2 pi t / P + phase)``: ``period_s`` P (3600),
                    ``phase_rad`` (0), ``rate`` its slope at t = 0) or
                    "creep" (a mount creeping logarithmically, ``rate T
                    ln(1 + t / T)``: ``time_constant_s`` T (1800), ``rate``
                    its slope at t = 0); see :func:`drift_signal`
time_offset         ``offset_ms`` and ``module`` ("modA"|"modB"|"modC", every
                    passage) or ``log`` (one file, e.g. ``"run03_modB"``):
                    that module's clock reads ``true time + offset``
channel_gain        ``channel``, ``factor``: sensors.csv states
                    ``factor x`` the true gain
lateral_imbalance   ``fraction`` (0.5): share of each axle load on the left
                    wheel
wheel_flat          ``axle`` (index in the train, int or list) or
                    ``vehicle`` (index in the consist: all its axles),
                    ``length_mm`` (50), ``depth_mm`` (``l^2 / (8 D)``,
                    a rounded flat: haversine dip once per revolution),
                    ``side`` ("both"), ``passages`` (default all)
==================  ========================================================
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from loadshare.errors import InputError
from loadshare.synth.config import EFFECT_NAMES
from loadshare.synth.sensors import label_x
from loadshare.synth.track import SupportLaw

_ALLOWED = {
    "voided_sleeper": {"sleeper", "gap_mm", "side"},
    "support_stiffness": {"sleeper", "factor", "factors", "profile", "gradient_per_m", "x_ref_m", "amplitude",
                          "wavelength_m", "phase_deg", "side"},
    "nonlinear_support": {"w_ref_mm", "n", "sleepers", "side"},
    "support_damping": {"factor", "extra_Ns_per_m", "sleeper", "side"},
    "transducer_drift": {"channel", "rate_mm_per_s", "rate_mm_per_h", "rate_per_s", "kind", "period_s", "phase_rad",
                         "time_constant_s"},
    "time_offset": {"module", "log", "offset_ms"},
    "channel_gain": {"channel", "factor"},
    "lateral_imbalance": {"fraction"},
    "wheel_flat": {"axle", "vehicle", "length_mm", "depth_mm", "side", "passages"},
}


def _err(i, msg, key=None):
    raise InputError(msg, key=f"effects[{i}]" + (f".{key}" if key else ""))


def _num(i, e, key, default=None, positive=False, nonneg=False):
    if key not in e:
        if default is None:
            _err(i, f"{e['effect']} needs {key!r}", key)
        return float(default)
    try:
        v = float(e[key])
    except (TypeError, ValueError):
        _err(i, f"{e['effect']}: {key} must be a number, got {e[key]!r}", key)
    if not np.isfinite(v) or (positive and v <= 0) or (nonneg and v < 0):
        _err(i, f"{e['effect']}: {key} must be {'> 0' if positive else '>= 0' if nonneg else 'finite'}, got {v}",
             key)
    return v


def _sides(i, e):
    s = str(e.get("side", "both"))
    if s not in ("both", "L", "R"):
        _err(i, f"{e['effect']}: side must be 'both', 'L' or 'R', got {s!r}", "side")
    return [0, 1] if s == "both" else [0 if s == "L" else 1]


@dataclass
class EffectSet:
    """Parsed effects, applied to track, wheels and sensors."""

    effects: list = field(default_factory=list)
    stiffness_factor: np.ndarray = None
    damping_factor: np.ndarray = None
    damping_extra: np.ndarray = None
    gaps: dict = field(default_factory=dict)
    stiffening: dict = field(default_factory=dict)
    left_fraction: float = 0.5
    flats: list = field(default_factory=list)
    drifts: list = field(default_factory=list)
    module_offset_s: dict = field(default_factory=dict)
    log_offset_s: dict = field(default_factory=dict)
    gain_factor: dict = field(default_factory=dict)

    def laws(self, ballast_k, ballast_c) -> dict:
        """``(sleeper, side) -> SupportLaw`` for the nonlinear halves."""
        keys = set(self.gaps) | set(self.stiffening)
        out = {}
        for key in sorted(keys):
            w_ref, n = self.stiffening.get(key, (np.inf, 1.0))
            out[key] = SupportLaw(float(ballast_k[key]), float(ballast_c[key]), self.gaps.get(key, 0.0), w_ref, n)
        return out

    def log_offset(self, module: str, log_stem: str) -> float:
        return self.log_offset_s.get(log_stem, self.module_offset_s.get(module, 0.0))


def parse_effects(effects, x_sleepers: np.ndarray, spacing: float, channels, n_passages: int) -> EffectSet:
    """Validate the effect dicts and turn them into an :class:`EffectSet`."""
    ns = len(x_sleepers)
    es = EffectSet(stiffness_factor=np.ones((ns, 2)), damping_factor=np.ones((ns, 2)),
                   damping_extra=np.zeros((ns, 2)))
    chan = {c.name: c for c in channels}
    modules = sorted({c.module for c in channels})

    def sleeper_of(i, e, key, label):
        try:
            x = label_x(label, spacing)
        except (TypeError, ValueError):
            _err(i, f"{e['effect']}: {key} must be a sleeper label like '3' or \"2'\", got {label!r}", key)
        j = int(round((x - x_sleepers[0]) / spacing))
        if j < 2 or j > ns - 3:
            _err(i, f"{e['effect']}: sleeper {label!r} is not on the simulated track", key)
        return j

    for i, e0 in enumerate(effects or []):
        if not isinstance(e0, dict) or e0.get("effect") not in EFFECT_NAMES:
            _err(i, f"unknown effect {e0!r} (known: {', '.join(EFFECT_NAMES)})")
        e = dict(e0)
        name = e["effect"]
        extra = set(e) - _ALLOWED[name] - {"effect"}
        if extra:
            _err(i, f"{name}: unknown parameter(s) {', '.join(sorted(extra))}", sorted(extra)[0])
        if name == "voided_sleeper":
            if "sleeper" not in e:
                _err(i, "voided_sleeper needs 'sleeper'", "sleeper")
            j = sleeper_of(i, e, "sleeper", e["sleeper"])
            g = _num(i, e, "gap_mm", positive=True) * 1e-3
            for s in _sides(i, e):
                es.gaps[(j, s)] = g
        elif name == "support_stiffness":
            sides = _sides(i, e)
            f = np.ones(ns)
            if "profile" in e:
                prof = e["profile"]
                xr = _num(i, e, "x_ref_m", default=-1.8)
                if prof == "linear":
                    gr = _num(i, e, "gradient_per_m")
                    f = 1.0 + gr * (x_sleepers - xr)
                elif prof == "sinusoidal":
                    A = _num(i, e, "amplitude")
                    lam = _num(i, e, "wavelength_m", positive=True)
                    ph = np.deg2rad(_num(i, e, "phase_deg", default=0.0))
                    f = 1.0 + A * np.sin(2 * np.pi * x_sleepers / lam + ph)
                else:
                    _err(i, f"support_stiffness: profile must be 'linear' or 'sinusoidal', got {prof!r}", "profile")
            elif "factors" in e:
                if not isinstance(e["factors"], dict) or not e["factors"]:
                    _err(i, "support_stiffness: factors must be a mapping label -> factor", "factors")
                for lab, val in e["factors"].items():
                    j = sleeper_of(i, e, "factors", lab)
                    f[j] = _num(i, {"effect": name, "factor": val}, "factor", positive=True)
            elif "sleeper" in e:
                j = sleeper_of(i, e, "sleeper", e["sleeper"])
                f[j] = _num(i, e, "factor", positive=True)
            else:
                _err(i, "support_stiffness needs 'sleeper' + 'factor', 'factors' or 'profile'")
            if np.any(f <= 0.02):
                _err(i, "support_stiffness: the factor falls to 0.02 or below on the track", "profile")
            for s in sides:
                es.stiffness_factor[:, s] *= f
        elif name == "nonlinear_support":
            wref = _num(i, e, "w_ref_mm", positive=True) * 1e-3
            n = _num(i, e, "n", default=2.0, positive=True)
            labels = e.get("sleepers", [str(k) for k in range(-1, 10)])
            labels = [str(v) for v in labels]
            # labels "-1", "0" mean 3' and 2'
            idx = []
            for lab in labels:
                if lab.lstrip("-").isdigit() and int(lab) < 1:
                    lab = f"{2 - int(lab)}'"
                idx.append(sleeper_of(i, e, "sleepers", lab))
            for j in idx:
                for s in _sides(i, e):
                    es.stiffening[(j, s)] = (wref, n)
        elif name == "support_damping":
            fac = _num(i, e, "factor", default=1.0, nonneg=True)
            add = _num(i, e, "extra_Ns_per_m", default=0.0, nonneg=True)
            rows = [sleeper_of(i, e, "sleeper", e["sleeper"])] if "sleeper" in e else list(range(ns))
            for s in _sides(i, e):
                es.damping_factor[rows, s] *= fac
                es.damping_extra[rows, s] += add
        elif name == "transducer_drift":
            ch = e.get("channel")
            if ch not in chan:
                _err(i, f"transducer_drift: unknown channel {ch!r}", "channel")
            if "rate_mm_per_s" in e or "rate_mm_per_h" in e:
                if chan[ch].unit != "mm":
                    _err(i, f"transducer_drift: {ch} is not a displacement channel, use rate_per_s", "channel")
                rate = (_num(i, e, "rate_mm_per_s") if "rate_mm_per_s" in e
                        else _num(i, e, "rate_mm_per_h") / 3600.0)
            else:
                rate = _num(i, e, "rate_per_s")
            kind = e.get("kind", "linear")
            if kind not in ("linear", "random_walk", "cycle", "creep"):
                _err(i, "transducer_drift: kind must be 'linear', 'random_walk', 'cycle' or 'creep', "
                     f"got {kind!r}", "kind")
            shape = {}
            if kind == "cycle":
                shape = {"period_s": _num(i, e, "period_s", default=3600.0, positive=True),
                         "phase_rad": _num(i, e, "phase_rad", default=0.0)}
            elif kind == "creep":
                shape = {"time_constant_s": _num(i, e, "time_constant_s", default=1800.0, positive=True)}
            es.drifts.append((ch, rate, kind, i, shape))
        elif name == "time_offset":
            off = _num(i, e, "offset_ms") * 1e-3
            if "log" in e:
                stem = str(e["log"]).split("/")[-1].rsplit(".", 1)[0]
                es.log_offset_s[stem] = off
            elif e.get("module") in modules:
                es.module_offset_s[e["module"]] = off
            else:
                _err(i, f"time_offset needs 'module' (one of {', '.join(modules)}) or 'log'", "module")
        elif name == "channel_gain":
            ch = e.get("channel")
            if ch not in chan:
                _err(i, f"channel_gain: unknown channel {ch!r}", "channel")
            es.gain_factor[ch] = es.gain_factor.get(ch, 1.0) * _num(i, e, "factor", positive=True)
        elif name == "lateral_imbalance":
            f = _num(i, e, "fraction")
            if not 0.0 < f < 1.0:
                _err(i, f"lateral_imbalance: fraction must be in (0, 1), got {f}", "fraction")
            es.left_fraction = f
        elif name == "wheel_flat":
            if ("axle" in e) == ("vehicle" in e):
                _err(i, "wheel_flat needs exactly one of 'axle' or 'vehicle'")
            key = "axle" if "axle" in e else "vehicle"
            vals = e[key] if isinstance(e[key], (list, tuple)) else [e[key]]
            try:
                vals = [int(v) for v in vals]
            except (TypeError, ValueError):
                _err(i, f"wheel_flat: {key} must be an integer index", key)
            if any(v < 0 for v in vals):
                _err(i, f"wheel_flat: {key} must be >= 0", key)
            length = _num(i, e, "length_mm", default=50.0, positive=True) * 1e-3
            depth = _num(i, e, "depth_mm", positive=True) * 1e-3 if "depth_mm" in e else None
            passages = e.get("passages", list(range(n_passages)))
            try:
                passages = [int(p) for p in (passages if isinstance(passages, (list, tuple)) else [passages])]
            except (TypeError, ValueError):
                _err(i, "wheel_flat: passages must be a list of passage indices", "passages")
            es.flats.append({"by": key, "index": vals, "length_m": length, "depth_m": depth,
                             "sides": _sides(i, e), "passages": passages, "effect_index": i})
        es.effects.append(e)
    return es


def drift_signal(t_abs: np.ndarray, rate: float, kind: str, rng: np.random.Generator, t0: float = 0.0,
                 w0: float = 0.0, period_s: float = 3600.0, phase_rad: float = 0.0,
                 time_constant_s: float = 1800.0) -> np.ndarray:
    """Drift [channel unit] at absolute times ``t_abs`` [s since campaign start].

    ``linear``: ``rate * t``.  ``cycle``: a temperature cycle of period ``P``
    = ``period_s``, ``rate P / (2 pi) sin(2 pi t / P + phase_rad)`` (slope
    ``rate`` at t = 0 for a zero phase).  ``creep``: a transducer's mount
    creeping, ``rate T ln(1 + t / T)`` with ``T`` = ``time_constant_s``
    (slope ``rate`` at t = 0, ``rate T / (T + t)`` later: neither linear nor
    settling to a level).  ``random_walk``: a Wiener process
    ``W`` with ``E[W(t)^2] = (rate * 1 s)^2 * t / 1 s`` (so ``rate`` is the
    RMS change in one second), sampled on the given (sorted) times.
    """
    if kind == "linear":
        return rate * t_abs
    if kind == "cycle":
        return rate * period_s / (2.0 * np.pi) * np.sin(2.0 * np.pi * t_abs / period_s + phase_rad)
    if kind == "creep":
        return rate * time_constant_s * np.log1p(np.maximum(t_abs, 0.0) / time_constant_s)
    dt = np.diff(t_abs, prepend=0.0)
    dt = np.maximum(dt, 0.0)
    return np.cumsum(rate * np.sqrt(dt) * rng.standard_normal(t_abs.size))


def flat_depth(length_m: float, diameter_m: float) -> float:
    """Depth [m] of a rounded (worn) flat of length ``l`` on a wheel of radius
    ``R = D/2``: ``l^2 / (16 R) = l^2 / (8 D)`` (half the sagitta of a fresh
    flat's chord, the depth of the haversine dip the wheel rolls through)."""
    return length_m ** 2 / (8.0 * diameter_m)
