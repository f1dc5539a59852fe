"""The library of candidate effects: small, documented extensions of the baseline.

Every effect has physical parameters (SI inside, field units in the report
keys), a place (``where``: a sleeper, a channel, a log file, or the whole
track) and acts on one stage of the forward model of
:mod:`loadshare.loop.model`:

``stiffness``  multiplies the support stiffness ``k_k`` of the sleepers
``support``    replaces the linear support law at one sleeper by a non-linear
               one, through its deficit ``D(w) = k w - R(w)`` (track Eq. 3)
``damping``    adds a viscous support force ``c dw/dt`` (first order in ``c``)
``channel``    acts on what a transducer reports: gain, drift, clock offset,
               roll of the sleeper under unequal wheel loads

Effects (displacement ``w`` [m], positive downward; reaction ``R`` [N]):

voided_sleeper(sleeper)      R = k max(w - g, 0): the sleeper hangs in a gap
                             ``g`` [m] before it bears on the ballast.
support_stiffness(sleeper)   k_s = f k0 at one sleeper (``f`` stiffness ratio).
support_stiffness({})        k(x) = k0 exp(gamma (x - x_c)): stiffness that
                             changes along the track (``gamma`` [1/m]).
nonlinear_support(sleeper|{}) R = k_b s (1 + (s / w_ref)^2) for s > 0: the
                             stiffening ballast (compression ``s``) under the
                             rail pad, at one sleeper or over the instrumented
                             zone (two sleepers beyond each end).
support_damping(sleeper)     R = k w + (c0 + c) dw/dt at one sleeper, ``c``
                             [N s/m] the damping beyond the track's uniform
                             ``c0`` (a baseline parameter); quasi-static, to
                             first order: w = w_lin - F c dw_lin/dt.
transducer_drift(channel)    y = w + r (t - t_mid), ``r`` [m/s].
channel_gain(channel)        y = g w (calibration factor ``g``, 1 = right).
time_offset(file)            y(t) = w(t - delta): the file's clock runs
                             ``delta`` [s] ahead of the others.
lateral_imbalance({})        wheel loads Q_L,R = Q (1 +- e)/2; the antisymmetric
                             part rolls the rigid sleepers (bed reacting at the
                             centroid of each half, y = +-L/4), seen at the
                             transducer's lateral position ``y_c`` (negative
                             on the left); see the class.
"""
from __future__ import annotations

import numpy as np

HOUR_S = 3600.0


class Effect:
    """A candidate effect: name, place, parameters and its hook on the model."""

    name = ""
    stage = ""
    param_names: tuple = ()
    #: starting points of the fit (internal SI values), tried in turn
    starts: tuple = ()
    lower: tuple = ()
    upper: tuple = ()
    #: parameters at which the effect does nothing
    null: tuple = ()
    #: typical size of each parameter (the optimiser works in these units)
    scale: tuple = ()

    def __init__(self, where: dict | None = None):
        self.where = dict(where or {})

    @property
    def n_params(self) -> int:
        return len(self.param_names)

    @property
    def key(self) -> tuple:
        return (self.name, tuple(sorted(self.where.items())))

    def label(self) -> str:
        w = ", ".join(f"{k} {v}" for k, v in self.where.items())
        return f"{self.name}({w})" if w else self.name

    def report(self, p, model) -> dict:
        """Parameters in field units, the unit in the key (SI names by default)."""
        return {n: float(v) for n, v in zip(self.param_names, p)}

    def bounds(self):
        return np.asarray(self.lower, float), np.asarray(self.upper, float)


class _SleeperEffect(Effect):
    def __init__(self, sleeper):
        super().__init__({"sleeper": str(sleeper)})
        self.sleeper = str(sleeper)


class VoidedSleeper(_SleeperEffect):
    """Gap ``g`` [m] between sleeper and ballast: ``R = k max(w - g, 0)``."""

    name = "voided_sleeper"
    stage = "support"
    param_names = ("gap_m",)
    starts = ((0.2e-3,), (0.6e-3,), (1.5e-3,))
    lower = (0.0,)
    upper = (6e-3,)
    scale = (1e-3,)
    null = (0.0,)

    def deficit(self, p, w, k, kp=np.inf):
        g = p[0]
        return k * np.minimum(w, g), k * (w < g)

    def report(self, p, model):
        return {"gap_mm": float(p[0] * 1e3)}


class NonlinearSupport(Effect):
    """Stiffening ballast ``R = k_b s (1 + (s / w_ref)^2)`` for ``s > 0`` under the
    rail pad ``k_pad`` (series): at one sleeper or (``where {}``) over the
    instrumented zone and two sleepers beyond each end; parameter
    ``u = 1 / w_ref^2`` [1/m^2] (0: linear).

    For a rail deflection ``w`` the ballast compression ``s`` solves
    ``k_pad (w - s) = k_b s (1 + u s^2)`` (Newton, from the linear ``s``);
    ``R = k_pad (w - s)``, ``k_b = (1/k - 1/k_pad)^-1``."""

    name = "nonlinear_support"
    stage = "support"
    param_names = ("inv_wref2_per_m2",)
    starts = ((1e6,), (1e7,))
    lower = (0.0,)
    upper = (1e9,)
    scale = (1e6,)
    null = (0.0,)

    def __init__(self, sleeper=None):
        super().__init__({} if sleeper is None else {"sleeper": str(sleeper)})
        self.sleeper = None if sleeper is None else str(sleeper)

    def deficit(self, p, w, k, kp=np.inf):
        u = float(p[0])
        kb = 1.0 / (1.0 / k - 1.0 / kp) if np.isfinite(kp) else k
        kpp = kp if np.isfinite(kp) else 1e6 * k
        s = w * kpp / (kpp + kb)
        on = s > 0
        for _ in range(8):
            ss = np.where(on, s, 0.0)
            f = kb * ss * (1 + u * ss * ss) - kpp * (w - ss)
            s = np.where(on, ss - f / (kb * (1 + 3 * u * ss * ss) + kpp), s)
        ss = np.where(on, s, 0.0)
        tang = kb * (1 + 3 * u * ss * ss)
        R = np.where(on, kpp * (w - s), k * w)
        dR = np.where(on, kpp * tang / (tang + kpp), k)
        return k * w - R, k - dR

    def report(self, p, model):
        u = float(p[0])
        return {"w_ref_mm": float(1e3 / np.sqrt(u)) if u > 0 else float("inf"), "n": 2.0}


class SleeperStiffness(_SleeperEffect):
    """Support stiffness of one sleeper ``k_s = f k0`` (parameter ``log f``)."""

    name = "support_stiffness"
    stage = "stiffness"
    param_names = ("log_ratio",)
    starts = ((np.log(0.6),), (np.log(1.6),))
    lower = (np.log(0.03),)
    upper = (np.log(30.0),)
    scale = (1.0,)
    null = (0.0,)

    def log_factor(self, p, model):
        out = np.zeros(model.n_model_sleepers)
        out[model.inst_model_idx[model.sleeper_index(self.sleeper)]] = p[0]
        return out

    def report(self, p, model):
        f = float(np.exp(p[0]))
        k = f * model.k0()
        kp = model.k_pad_fitted()
        kb0 = 1.0 / (1.0 / model.k0() - 1.0 / kp) if kp > model.k0() else float("nan")
        kb = 1.0 / (1.0 / k - 1.0 / kp) if kp > k else float("inf")
        return {"stiffness_ratio": f, "ballast_stiffness_ratio": float(kb / kb0), "k_kN_per_mm": k * 1e-6}


class StiffnessGradient(Effect):
    """Support stiffness changing along the track, ``k(x) = k0 exp(gamma (x - x_c))``."""

    name = "support_stiffness"
    stage = "stiffness"
    param_names = ("gamma_per_m",)
    starts = ((0.05,), (-0.05,))
    lower = (-1.0,)
    upper = (1.0,)
    scale = (0.1,)
    null = (0.0,)

    def __init__(self):
        super().__init__({})

    def log_factor(self, p, model):
        return p[0] * (model.x_model - model.x_centre)

    def report(self, p, model):
        x = model.data.sleeper_x_m
        kp = model.k_pad_fitted()

        def kb(xx):
            k = model.k0() * np.exp(p[0] * (xx - model.x_centre))
            return 1.0 / (1.0 / k - 1.0 / kp) if kp > k else float("inf")

        lo, hi = float(x.min()), float(x.max())
        return {"change_per_m": float(np.expm1(p[0])),
                "ballast_gradient_per_m": float((kb(hi) - kb(lo)) / (kb(model.x_centre) * (hi - lo))),
                "k_first_kN_per_mm": float(model.k0() * np.exp(p[0] * (lo - model.x_centre)) * 1e-6),
                "k_last_kN_per_mm": float(model.k0() * np.exp(p[0] * (hi - model.x_centre)) * 1e-6)}


class SupportDamping(Effect):
    """Viscous support ``c`` [N s/m] at one sleeper, or at every sleeper (``where {}``)."""

    name = "support_damping"
    stage = "damping"
    param_names = ("c_N_s_per_m",)
    starts = ((5e4,),)
    lower = (-2e6,)
    upper = (2e7,)
    scale = (1e5,)
    null = (0.0,)

    def __init__(self, sleeper=None):
        super().__init__({} if sleeper is None else {"sleeper": str(sleeper)})
        self.sleeper = None if sleeper is None else str(sleeper)

    def report(self, p, model):
        return {"c_kN_s_per_m": float(p[0] * 1e-3)}


class _ChannelEffect(Effect):
    stage = "channel"

    def __init__(self, channel):
        super().__init__({"channel": str(channel)})
        self.channel = str(channel)


class ChannelGain(_ChannelEffect):
    """Calibration factor of one channel, ``y = g w`` (parameter ``g - 1``)."""

    name = "channel_gain"
    param_names = ("gain_minus_1",)
    starts = ((0.0,),)
    lower = (-0.9,)
    upper = (5.0,)
    scale = (0.1,)
    null = (0.0,)
    linear = True

    def factor(self, p, model):
        out = np.ones(model.n_channels)
        out[model.channel_index(self.channel)] = 1.0 + p[0]
        return out

    def report(self, p, model):
        return {"gain": float(1.0 + p[0])}


class TransducerDrift(_ChannelEffect):
    """Zero drift of one channel, ``y = w + r (t - t_mid)`` (``r`` [m/s])."""

    name = "transducer_drift"
    param_names = ("rate_m_per_s",)
    starts = ((0.0,),)
    lower = (-1e-5,)
    upper = (1e-5,)
    scale = (1e-7,)
    null = (0.0,)
    linear = True

    def add(self, p, model, passage):
        out = np.zeros((passage.n_samples, model.n_channels))
        out[:, model.channel_index(self.channel)] = p[0] * (passage.t - model.t_mid)
        return out

    def report(self, p, model):
        return {"drift_mm_per_h": float(p[0] * 1e3 * HOUR_S)}


class TimeOffset(Effect):
    """Clock offset of one log file or of one DAQ stream (all its files):
    ``y(t) = w(t - delta)`` for its channels (``delta`` [s]).

    Every passage's timing is itself estimated, so only relative offsets
    exist: a stream's offset is against the stream with most channels, a
    file's against the other files of its passage."""

    name = "time_offset"
    stage = "channel"
    param_names = ("delta_s",)
    starts = ((0.0,), (0.02,), (-0.02,))
    lower = (-0.5,)
    upper = (0.5,)
    scale = (0.01,)
    null = (0.0,)

    def __init__(self, file=None, stream=None):
        super().__init__({"file": str(file)} if file is not None else {"stream": str(stream)})
        self.file = None if file is None else str(file)
        self.stream = None if stream is None else str(stream)

    def shift(self, p, model, passage):
        if self.file is not None:
            return np.array([p[0] if f == self.file else 0.0 for f in passage.files])
        return np.array([p[0] if c.stream == self.stream else 0.0 for c in model.data.channels])

    def passages_touched(self, model):
        if self.file is None:
            return None
        return [i for i, p in enumerate(model.data.passages) if self.file in p.files]

    def report(self, p, model):
        return {"offset_ms": float(p[0] * 1e3)}


class LateralImbalance(Effect):
    """Unequal wheel loads ``Q_L,R = Q (1 +- e)/2`` rolling the sleepers.

    The antisymmetric part ``+- e Q / 2`` deflects the rails oppositely; each
    rail seat is then supported by its pad in series with the roll of the
    sleeper, whose bed reacts at the centroid of each half (``y = +-L/4``):
    per seat ``k_roll = 2 k_b (L/4)^2 / b^2``.  The rail pair is the
    baseline beam with supports ``(1/k_pad + 1/(2 k_roll))^-1`` under loads
    ``e Q``; the sleeper point at ``y`` moves by ``-2 y / b`` times the seat's
    roll displacement ``R_anti / (2 k_roll)``.  Computed by
    :meth:`LoopModel.roll_response`."""

    name = "lateral_imbalance"
    stage = "channel"
    param_names = ("e",)
    starts = ((0.0,),)
    lower = (-0.9,)
    upper = (0.9,)
    scale = (0.1,)
    null = (0.0,)
    linear = True

    def __init__(self):
        super().__init__({})

    roll = True

    def report(self, p, model):
        return {"imbalance_fraction": float(p[0]), "left_fraction": float(0.5 * (1.0 + p[0]))}


LIBRARY_NAMES = ("voided_sleeper", "support_stiffness", "nonlinear_support", "support_damping",
                 "transducer_drift", "time_offset", "channel_gain", "lateral_imbalance")


def candidate_library(model, names=None) -> list[Effect]:
    """Every candidate at every place the campaign allows.

    ``names`` restricts the library to those effect names.
    """
    d = model.data
    out: list[Effect] = []
    for s in d.sleeper_labels:
        out += [VoidedSleeper(s), SleeperStiffness(s), NonlinearSupport(s), SupportDamping(s)]
    out += [StiffnessGradient(), NonlinearSupport(None), LateralImbalance()]
    for c in d.channel_names:
        out += [ChannelGain(c), TransducerDrift(c)]
    # clock offsets are relative: a stream (DAQ module) against the others,
    # or one log file against the rest of its stream
    # (the stream with most channels is the reference clock)
    count = {}
    for c in d.channels:
        count[c.stream] = count.get(c.stream, 0) + 1
    streams = sorted(count, key=lambda s: (-count[s], s))
    if len(streams) > 1:
        out += [TimeOffset(stream=s) for s in streams[1:]]
    files = sorted({f for p in d.passages for f in p.files if f})
    if len(files) > len(streams):
        out += [TimeOffset(file=f) for f in files]
    if names is not None:
        out = [e for e in out if e.name in set(names)]
    return out
