"""A train passage as the track models see it: when each axle is where.

The passage-level estimators (:class:`~loadshare.models.WinklerBeam`,
:class:`~loadshare.models.DiscreteBeam`) take ``X`` as a list of
:class:`TrainPassage` and ``y`` as the measured sleeper displacement of each
passage, ``(n_samples, n_channels)`` in metres, positive downward.

Axle kinematics (constant speed over the instrumented zone)::

    x_front(t) = x_front0_m + direction * speed_mps * (t - t_ref_s)
    x_a(t)     = x_front(t) - direction * axle_offsets_m[a]

``x`` in metres along the track (the campaign's ``x_m``), ``t`` in seconds,
``direction`` +1 for a train travelling toward increasing ``x``, -1 the other
way, ``axle_offsets_m[a] >= 0`` the distance of axle ``a`` behind the first
axle (the campaign's ``axle_offset_m``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from loadshare.sharing.ratios import RatioInputError

__all__ = ["TrainPassage", "as_passages", "stack_measurements"]


@dataclass(frozen=True)
class TrainPassage:
    """One train passage over the instrumented sleepers.

    Parameters
    ----------
    time_s : (n,) sample times, s (strictly increasing).
    x_front0_m : position of the first axle at ``t_ref_s``, m.
    speed_mps : train speed, m/s (> 0).
    direction : +1 or -1 (sense of travel along ``x``).
    axle_offsets_m : (n_axles,) distance of each axle behind the first, m.
    axle_loads_N : (n_axles,) vertical load of each wheel on the modelled
        rail, N (half the axle load unless a lateral imbalance is known).
    x_m : (n_channels,) position of the sleeper under each displacement
        channel, m (several channels may share a sleeper: L, C, R).
    t_ref_s : time at which the first axle is at ``x_front0_m``, s.
    name : identifier (the campaign's passage id), optional.
    """

    time_s: np.ndarray
    x_front0_m: float
    speed_mps: float
    direction: int
    axle_offsets_m: np.ndarray
    axle_loads_N: np.ndarray
    x_m: np.ndarray
    t_ref_s: float = 0.0
    name: str = ""
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        t = np.asarray(self.time_s, dtype=float)
        off = np.atleast_1d(np.asarray(self.axle_offsets_m, dtype=float))
        q = np.atleast_1d(np.asarray(self.axle_loads_N, dtype=float))
        x = np.atleast_1d(np.asarray(self.x_m, dtype=float))
        who = f"passage {self.name}: " if self.name else "passage: "
        if t.ndim != 1 or t.size < 1:
            raise RatioInputError(who + "time_s must be a 1-D array with at least one sample")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise RatioInputError(who + "time_s must be strictly increasing")
        if off.ndim != 1 or q.shape != off.shape:
            raise RatioInputError(who + f"{off.size} axle offsets but {q.size} axle loads")
        if np.any(~np.isfinite(off)) or np.any(off < 0):
            raise RatioInputError(who + "axle offsets must be finite and >= 0 (distance behind the first axle)")
        if np.any(~np.isfinite(q)) or np.any(q < 0):
            raise RatioInputError(who + "axle loads must be finite and >= 0 N")
        if not (np.isfinite(self.speed_mps) and self.speed_mps > 0):
            raise RatioInputError(who + f"speed must be positive, got {self.speed_mps!r} m/s")
        if self.direction not in (1, -1):
            raise RatioInputError(who + f"direction must be +1 or -1, got {self.direction!r}")
        if x.ndim != 1 or x.size < 1 or np.any(~np.isfinite(x)):
            raise RatioInputError(who + "x_m must hold one finite position per channel")
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "axle_offsets_m", off)
        object.__setattr__(self, "axle_loads_N", q)
        object.__setattr__(self, "x_m", x)
        object.__setattr__(self, "direction", int(self.direction))

    @property
    def n_samples(self) -> int:
        return self.time_s.size

    @property
    def n_channels(self) -> int:
        return self.x_m.size

    def front_x_m(self, t=None) -> np.ndarray:
        """Position of the first axle (m) at times ``t`` (default ``time_s``)."""
        t = self.time_s if t is None else np.asarray(t, dtype=float)
        return self.x_front0_m + self.direction * self.speed_mps * (t - self.t_ref_s)

    def axle_x_m(self, t=None) -> np.ndarray:
        """Axle positions (n_t, n_axles), m."""
        return self.front_x_m(t)[:, None] - self.direction * self.axle_offsets_m[None, :]

    def time_window(self, axle: int, x_lo: float, x_hi: float) -> slice:
        """Sample slice during which axle ``axle`` lies in ``[x_lo, x_hi]``.

        Positions are monotone in time, so the window is found by bisection
        on ``time_s`` instead of evaluating every sample."""
        v = self.direction * self.speed_mps
        x0 = self.x_front0_m - self.direction * self.axle_offsets_m[axle]
        ta, tb = sorted(((x_lo - x0) / v + self.t_ref_s, (x_hi - x0) / v + self.t_ref_s))
        return slice(int(np.searchsorted(self.time_s, ta, "left")),
                     int(np.searchsorted(self.time_s, tb, "right")))

    def axle_windows(self, x_lo: float, x_hi: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`time_window` of every axle as (start, stop) index arrays, for the kernels."""
        n_ax = self.axle_offsets_m.size
        start = np.empty(n_ax, dtype=np.int64)
        stop = np.empty(n_ax, dtype=np.int64)
        for a in range(n_ax):
            sl = self.time_window(a, x_lo, x_hi)
            start[a], stop[a] = sl.start, sl.stop
        return start, stop


def as_passages(X) -> list[TrainPassage]:
    """``X`` as a list of :class:`TrainPassage` (one passage or many)."""
    if isinstance(X, TrainPassage):
        return [X]
    try:
        out = list(X)
    except TypeError:
        raise RatioInputError("X must be a TrainPassage or a list of them") from None
    if not out:
        raise RatioInputError("X holds no passage")
    for p in out:
        if not isinstance(p, TrainPassage):
            raise RatioInputError(f"X must hold TrainPassage objects, got {type(p).__name__}")
    return out


def stack_measurements(passages: list[TrainPassage], y) -> list[np.ndarray]:
    """``y`` as one (n_samples, n_channels) array per passage.

    ``y`` is either a list with one array per passage or a single array with
    the passages' samples stacked in order (what :meth:`predict` returns)."""
    shapes = [(p.n_samples, p.n_channels) for p in passages]
    if isinstance(y, np.ndarray) or not isinstance(y, (list, tuple)):
        arr = np.asarray(y, dtype=float)
        if arr.ndim == 1 and all(s[1] == 1 for s in shapes):
            arr = arr[:, None]
        total = sum(s[0] for s in shapes)
        if arr.ndim != 2 or arr.shape[0] != total or any(s[1] != arr.shape[1] for s in shapes):
            raise RatioInputError(f"measured displacement has shape {arr.shape}, expected "
                                  f"({total}, {shapes[0][1]}): stacked samples of every passage by channel")
        cuts = np.cumsum([0] + [s[0] for s in shapes])
        return [arr[cuts[i]:cuts[i + 1]] for i in range(len(shapes))]
    ys = [np.asarray(v, dtype=float) for v in y]
    if len(ys) != len(passages):
        raise RatioInputError(f"{len(ys)} measured arrays for {len(passages)} passages")
    for i, (v, s) in enumerate(zip(ys, shapes)):
        if v.ndim == 1 and s[1] == 1:
            v = ys[i] = v[:, None]
        if v.shape != s:
            raise RatioInputError(f"passage {passages[i].name or i}: measured displacement has shape "
                                  f"{v.shape}, expected {s} (samples, channels)")
    return ys
