"""The loop's inputs: measured sleeper displacements per passage, on one time base.

For every passage the displacement channels are block-averaged onto a common
time base of ``rate_hz`` (default 100 Hz; the quasi-static response of a
45 km/h train changes over ~0.05 s per sleeper bay, so nothing of the track
response is lost and white transducer noise drops by the square root of the
block length).  The window runs from ``pre_s`` before the first axle
reaches the modelled beam to ``post_s`` after the last one has left, so that
every passage carries quiet samples that fix the channel zero levels.

Axle kinematics per passage.  At constant speed axle ``j`` is at

    x_j(t) = x_ref + d v (t - t_j,ref)                                   [m]

with ``t_j,ref`` the time it is above the reference sleeper (from the
passage's axle times), ``d`` the direction and ``v`` the speed [m/s].  A
train that accelerates or brakes is one rigid body moving along the track:

    x_j(t) = X(t) + c_j,   X(t) = d (v_0 (t - t_c) + a (t - t_c)^2 / 2)     [m]

with ``c_j`` each axle's place in the train, fitted by linear least
squares to every axle's time over every instrumented sleeper
(``x_j(t_jk) = x_k``); where the quadratic would bring the speed below a
quarter of ``v_0`` (a train coming to rest) it goes on at that speed, so a
braking train never reverses.  A passage
whose axle times fit the constant speed to a microsecond keeps the first
form exactly.  Displacements are in metres, positive downward; loads in
newtons.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from loadshare.errors import InputError


@dataclass
class ChannelInfo:
    """One displacement channel (positions in m)."""

    name: str
    sleeper: str
    x_m: float
    y_m: float
    side: str
    stream: str = ""


@dataclass
class PassageData:
    """One passage on the loop's time base.

    ``y`` (n_samples, n_channels) measured displacement [m] (NaN missing),
    ``x_axle`` (n_samples, n_axles) axle positions [m], ``load_N`` axle
    loads [N], ``axle_vehicle`` index of each axle's vehicle, ``axle_in_vehicle``
    its rank inside the vehicle, ``files`` the log file holding each channel's
    samples of this passage.
    """

    name: str
    t: np.ndarray
    y: np.ndarray
    x_axle: np.ndarray
    load_N: np.ndarray
    direction: int
    speed_mps: float
    axle_vehicle: np.ndarray
    axle_in_vehicle: np.ndarray
    files: list
    vehicle_names: list = field(default_factory=list)
    #: impacts on the accelerometer and rail-seat load channels
    #: (:func:`axle_impacts`): ``energy`` (n_axles, n_aux), ``total`` and
    #: ``events`` (n_aux,)
    impact: dict | None = None
    #: the rail-seat load channels of ``LoopData.clock_channels`` block-averaged
    #: onto ``t`` (n_samples, n_clock) [N], NaN where missing: the clocks the
    #: displacement logs' offsets are referred to (:mod:`loadshare.loop.clocks`)
    clock_y: np.ndarray | None = None
    #: the log file holding each of those channels' samples of this passage
    clock_files: list = field(default_factory=list)
    #: the accelerometers of ``LoopData.accelerometers`` block-averaged onto
    #: ``t`` (n_samples, n_acc) [m/s^2], NaN where missing
    acc_y: np.ndarray | None = None
    #: each axle's split of its load between the wheels, ``Q_L,R = Q_j (1 +- e_j) / 2``
    #: (estimated with the loads, :func:`loadshare.loop.baseline.refine_loads`); ``None``: even
    wheel_split: np.ndarray | None = None

    @property
    def n_samples(self) -> int:
        return self.t.size


@dataclass
class LoopData:
    """Everything the loop fits: channels, passages, track geometry.

    ``sleeper_labels`` / ``sleeper_x_m`` the instrumented sleepers (label
    order of the paper), ``spacing_m`` the sleeper spacing, ``EI`` the
    track bending stiffness [N m^2], ``sleeper_length_m`` and
    ``rail_centres_m`` (lateral distance of the two rail seats) for the
    roll of a sleeper under unequal wheel loads.
    """

    channels: list
    passages: list
    sleeper_labels: list
    sleeper_x_m: np.ndarray
    spacing_m: float
    EI: float
    rate_hz: float
    sleeper_length_m: float = 2.5
    rail_centres_m: float = 1.505
    raw_noise_m: float = float("nan")
    source: str = ""
    #: axle loads are known (a simulation's truth) rather than estimated from the logs
    loads_known: bool = False
    #: the accelerometer and rail-seat load channels behind ``PassageData.impact``
    aux_channels: list = field(default_factory=list)
    #: rail-seat load channels behind ``PassageData.clock_y``: (name, sleeper
    #: label, stream) each
    clock_channels: list = field(default_factory=list)
    #: the rail seat (``L``/``R``, or ``C`` where not given) of each of them
    clock_sides: list = field(default_factory=list)
    #: the accelerometers: (name, stream, sleeper label or None) each
    accelerometers: list = field(default_factory=list)

    @property
    def channel_names(self) -> list:
        return [c.name for c in self.channels]

    def subset(self, idx) -> "LoopData":
        """The same campaign restricted to the passages ``idx``."""
        out = LoopData(**{**self.__dict__})
        out.passages = [self.passages[i] for i in idx]
        return out


def block_average(t, y, t0, rate_hz, n):
    """Mean of the samples ``y(t)`` in the bins ``[t0 + i/rate, t0 + (i+1)/rate)``,
    ``i < n``; NaN where a bin holds no finite sample."""
    i = np.floor((np.asarray(t) - t0) * rate_hz).astype(np.int64)
    ok = (i >= 0) & (i < n) & np.isfinite(y)
    s = np.bincount(i[ok], weights=y[ok], minlength=n)[:n]
    c = np.bincount(i[ok], minlength=n)[:n]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(c > 0, s / np.maximum(c, 1), np.nan)


def axle_positions(t, axle_time_ref_s, x_ref_m, direction, speed_mps):
    """``x_j(t)`` (n_t, n_axles) for axles above ``x_ref_m`` at ``axle_time_ref_s``."""
    return x_ref_m + direction * speed_mps * (np.asarray(t)[:, None] - np.asarray(axle_time_ref_s)[None, :])


class TrainMotion:
    """Positions of the axles of one passage from their times over the
    instrumented sleepers (see the module docstring): the rigid-train
    quadratic ``X(t)`` through every ``(t_jk, x_k)``, or the constant speed.

    ``axle_time_s`` (n_axles, n_sleepers) [s] (NaN where not seen),
    ``sleeper_x_m`` (n_sleepers,) [m], ``direction`` +-1, ``speed_mps`` the
    passage's mean speed [m/s] (used where an axle has a single time)."""

    def __init__(self, axle_time_s, sleeper_x_m, direction, speed_mps, ref=None):
        at = np.asarray(axle_time_s, float)
        px = np.asarray(sleeper_x_m, float)
        self.d = int(direction)
        self.v = float(speed_mps)
        ok = np.isfinite(at) & np.isfinite(px)[None, :]
        if ref is None:
            ref = int(np.nanargmin(np.abs(px))) if np.any(np.isfinite(px)) else 0
        self.x_ref = float(px[ref])
        t_ref = at[:, ref].copy()
        for j in np.nonzero(~np.isfinite(t_ref))[0]:
            k = np.nonzero(ok[j])[0]
            if k.size:
                t_ref[j] = at[j, k[0]] - self.d * (px[k[0]] - self.x_ref) / self.v
        self.t_ref = t_ref
        jj, kk = np.nonzero(ok)
        dev = at[jj, kk] - (t_ref[jj] + self.d * (px[kk] - self.x_ref) / self.v)
        self.constant = bool(dev.size == 0 or np.max(np.abs(dev)) < 1e-6)
        if self.constant:
            return
        t = at[jj, kk]
        self.t_c = float(np.mean(t))
        tau = t - self.t_c
        n_ax = at.shape[0]
        M = np.zeros((t.size, 2 + n_ax))
        M[:, 0] = self.d * tau
        M[:, 1] = self.d * 0.5 * tau**2
        M[np.arange(t.size), 2 + jj] = 1.0
        seen = np.unique(jj)
        cols = np.r_[0, 1, 2 + seen]
        sol, *_ = np.linalg.lstsq(M[:, cols], px[kk], rcond=None)
        self.v0, self.a = float(sol[0]), float(sol[1])
        self.t_lo, self.t_hi = float(t.min()), float(t.max())
        c = np.full(n_ax, np.nan)
        c[seen] = sol[2:]
        # an axle never seen: its place from the constant-speed reference time
        miss = ~np.isfinite(c) & np.isfinite(t_ref)
        c[miss] = self.x_ref - self._X(t_ref[miss])
        self.c = c

    def _X(self, t):
        t = np.asarray(t, float)
        # the quadratic holds while the speed stays above a quarter of v_0;
        # beyond that (a train coming to rest) it goes on at that speed
        v_min = 0.25 * abs(self.v0)
        lo, hi = -np.inf, np.inf
        if self.a > 0:
            lo = (v_min - self.v0) / self.a
        elif self.a < 0:
            hi = (v_min - self.v0) / self.a
        tau = np.clip(t - self.t_c, lo, hi)
        x = self.v0 * tau + 0.5 * self.a * tau**2
        x = x + np.where(t - self.t_c < lo, v_min * (t - self.t_c - lo), 0.0)
        x = x + np.where(t - self.t_c > hi, v_min * (t - self.t_c - hi), 0.0)
        return self.d * x

    def positions(self, t):
        """``x_j(t)`` (n_t, n_axles) [m]."""
        if self.constant:
            return axle_positions(t, self.t_ref, self.x_ref, self.d, self.v)
        return self._X(np.asarray(t, float))[:, None] + self.c[None, :]

    def window(self, x_lo_m, x_hi_m, pre_s, post_s):
        """From ``pre_s`` before the first axle enters ``[x_lo, x_hi]`` to
        ``post_s`` after the last one leaves it [s]."""
        if self.constant:
            return passage_window(self.t_ref, self.d, self.v, self.x_ref, x_lo_m, x_hi_m, pre_s, post_s)
        c = self.c[np.isfinite(self.c)]
        x_in = (x_lo_m if self.d > 0 else x_hi_m) - (c.max() if self.d > 0 else c.min())
        x_out = (x_hi_m if self.d > 0 else x_lo_m) - (c.min() if self.d > 0 else c.max())
        span = abs(x_hi_m - x_lo_m) + float(np.ptp(c)) + 10.0
        tg = np.linspace(self.t_lo - span / self.v - 60.0, self.t_hi + span / self.v + 60.0, 20001)
        xg = self.d * self._X(tg)
        t_in = float(np.interp(self.d * x_in, xg, tg))
        t_out = float(np.interp(self.d * x_out, xg, tg))
        return t_in - pre_s, t_out + post_s


def passage_window(axle_time_ref_s, direction, speed_mps, x_ref_m, x_lo_m, x_hi_m, pre_s, post_s):
    """Time window from ``pre_s`` before the first axle enters ``[x_lo, x_hi]`` to
    ``post_s`` after the last axle leaves it [s]."""
    tr = np.asarray(axle_time_ref_s, float)
    tr = tr[np.isfinite(tr)]
    d_in = (x_lo_m - x_ref_m) if direction > 0 else (x_hi_m - x_ref_m)
    d_out = (x_hi_m - x_ref_m) if direction > 0 else (x_lo_m - x_ref_m)
    t_in = tr.min() + direction * d_in / speed_mps
    t_out = tr.max() + direction * d_out / speed_mps
    return t_in - pre_s, t_out + post_s


def axle_impacts(t, v, x_axle_fn, x_channel_m, load_N, reach_m=1.5, smooth_s=0.04, ratio=4.0):
    """Impacts on one accelerometer or rail-seat load signal, and the axles
    that can have made them.

    The fast part of the signal is the signal minus its running median over
    ``smooth_s`` (the quasi-static rail-seat load and slow drift go; impacts,
    a few milliseconds long, stay).  Each axle's ordinary peak is the largest
    fast value while it is the axle nearest to the channel, per newton of
    its load; an *impact* is a local maximum of the fast part above
    ``ratio`` times the median of those peaks (events closer than 20 ms
    merged).  A wheel flat strikes once a wheel circumference wherever the
    wheel then is, so every one of its impacts finds the flat axle within
    ``reach_m`` of the channel, while a neighbouring axle is there for only
    some of them.

    Returns ``(energy (n_axles,), total, n_events)``: the squared impact
    amplitudes summed over the impacts with the axle within reach, their sum
    over all impacts, and the number of impacts."""
    t = np.asarray(t, float)
    v = np.asarray(v, float)
    n_ax = len(load_N)
    energy = np.zeros(n_ax)
    if t.size < 16:
        return energy, 0.0, 0
    from scipy.ndimage import median_filter
    from scipy.signal import find_peaks

    dt = float(np.median(np.diff(t)))
    n = max(int(round(smooth_s / dt)) | 1, 3)
    ok = np.isfinite(v)
    vv = np.where(ok, v, np.nanmedian(v) if ok.any() else 0.0)
    fast = np.abs(vv - median_filter(vv, size=n, mode="nearest"))
    fast[~ok] = 0.0
    X = x_axle_fn(t)
    nearest = np.argmin(np.abs(X - x_channel_m), axis=1)
    load = np.asarray(load_N, float)
    peaks = np.full(n_ax, np.nan)
    for j in range(n_ax):
        near = (np.abs(X[:, j] - x_channel_m) < 0.9) & (nearest == j)
        if np.any(near) and load[j] > 0:
            peaks[j] = float(np.max(fast[near])) / load[j]
    if not np.isfinite(peaks).any():
        return energy, 0.0, 0
    # the ordinary level at each axle: its load times the median peak per newton
    level = np.nanmedian(peaks) * load[nearest]
    idx, _ = find_peaks(fast, height=0.0, distance=max(int(round(0.02 / dt)), 1))
    idx = idx[fast[idx] > ratio * level[idx]]
    total = 0.0
    for i in idx:
        amp2 = float(fast[i]) ** 2
        total += amp2
        energy[np.abs(X[i] - x_channel_m) < reach_m] += amp2
    return energy, total, int(idx.size)


def _sort_key(label):
    base = str(label).rstrip("'")
    try:
        return (0, float(base), len(str(label)) - len(base))
    except ValueError:
        return (1, str(label), 0)


def _file_spans(tree, stream):
    """``[(file, t0, t1)]`` of the log files of ``stream``.

    The campaign contract names the files of a stream (group attribute
    ``files``) but not their time spans; spans are read from the optional
    attributes ``file_t_start_s`` / ``file_t_end_s`` (comma separated, same
    order) and otherwise every file of the stream is taken to cover it all.
    """
    try:
        attrs = tree["signals"][stream].attrs
    except KeyError:
        return [("", -np.inf, np.inf)]
    files = [f.strip() for f in str(attrs.get("files", "")).split(",") if f.strip()]
    t0s = attrs.get("file_t_start_s")
    t1s = attrs.get("file_t_end_s")
    if files and t0s is not None and t1s is not None:
        a = np.atleast_1d(np.asarray(str(t0s).split(",") if isinstance(t0s, str) else t0s, float))
        b = np.atleast_1d(np.asarray(str(t1s).split(",") if isinstance(t1s, str) else t1s, float))
        if a.size == len(files) == b.size:
            return list(zip(files, a, b))
    if len(files) == 1:
        return [(files[0], -np.inf, np.inf)]
    return [(",".join(files), -np.inf, np.inf)] if files else [("", -np.inf, np.inf)]


def _file_at(spans, t_mid):
    for name, a, b in spans:
        if a <= t_mid <= b:
            return name
    return spans[0][0]


def from_tree(tree, *, rate_hz=100.0, pre_s=1.0, post_s=1.0, margin_m=6.0, passages=None) -> LoopData:
    """Assemble the loop's inputs from a campaign tree.

    Passages (axle times, speeds, directions, axle loads) are those stored
    in ``/passages`` by :mod:`loadshare.passages.finder`, found from the logs when
    the campaign holds none, or the list ``passages`` given (objects with
    the attributes of :class:`loadshare.passages.finder.Passage`).
    """
    import data_schema
    from loadshare.passages.finder import get_passages
    from loadshare.passages.sleepers import window
    from loadshare.loop.track import track_bending_stiffness

    sensors = data_schema.sensors_frame(tree)
    disp = sensors[(sensors["quantity"] == "displacement")]
    if "status" in disp:
        disp = disp[disp["status"] != "dead"]
    if disp.empty:
        raise InputError("the campaign holds no working displacement channel; the loop needs sleeper displacements")
    channels = []
    for name, row in disp.iterrows():
        channels.append(ChannelInfo(str(name), str(row["sleeper"]), float(row["x_m"]),
                                    float(row.get("y_m", np.nan)), str(row.get("side", "C")),
                                    str(row.get("stream", ""))))
    channels.sort(key=lambda c: (_sort_key(c.sleeper), "LCR".find(c.side) if c.side in "LCR" else 9, c.name))
    labels = sorted({c.sleeper for c in channels}, key=_sort_key)
    sx = np.array([np.mean([c.x_m for c in channels if c.sleeper == s]) for s in labels])
    attrs = tree.attrs
    spacing = float(attrs.get("track_sleeper_spacing_m", np.nan))
    if not np.isfinite(spacing) or spacing <= 0:
        raise InputError("track sleeper spacing is missing", key="track.sleeper_spacing_m")
    EI = track_bending_stiffness(str(attrs.get("track_rail", "CHN60N")))
    length = float(attrs.get("track_sleeper_length_m", 2.5) or 2.5)
    gauge = float(attrs.get("track_gauge_m", 1.435) or 1.435)
    ps = passages if passages is not None else get_passages(tree)
    if not ps:
        raise InputError("the campaign holds no train passage; nothing to fit")
    spans = {c.stream: _file_spans(tree, c.stream) for c in channels}
    aux = sensors[sensors["quantity"].isin(["acceleration", "rail_seat_load"])]
    if "status" in aux:
        aux = aux[aux["status"] != "dead"]
    is_clock = [(name, row) for name, row in aux.iterrows()
                if row["quantity"] == "rail_seat_load" and str(row["sleeper"]) in labels]
    clock = [(str(name), str(row["sleeper"]), str(row.get("stream", ""))) for name, row in is_clock]
    clock_sides = [str(row.get("side", "C")) for _, row in is_clock]
    accelerometers = [(str(name), str(row.get("stream", "")),
                       str(row["sleeper"]) if str(row["sleeper"]) in labels else None)
                      for name, row in aux.iterrows() if row["quantity"] == "acceleration"]
    aux = [(str(name), float(row["x_m"])) for name, row in aux.iterrows() if np.isfinite(float(row["x_m"]))]
    for _, _, stream in clock:
        spans.setdefault(stream, _file_spans(tree, stream))
    x_lo, x_hi = sx.min() - margin_m, sx.max() + margin_m
    out = []
    for p in ps:
        motion = TrainMotion(p.axle_time_s, p.sleeper_x_m, p.direction, p.speed_mps)
        t0, t1 = motion.window(x_lo, x_hi, pre_s, post_s)
        n = int(np.floor((t1 - t0) * rate_hz))
        t = t0 + (np.arange(n) + 0.5) / rate_hz
        y = np.full((n, len(channels)), np.nan)
        for ci, c in enumerate(channels):
            tt, vv = window(tree, c.name, t0, t1)
            y[:, ci] = block_average(tt, vv, t0, rate_hz, n)
        impact = None
        wins = {name: window(tree, name, t0, t1) for name in {a for a, _ in aux} | {c for c, _, _ in clock}}
        if aux:
            loads = np.asarray(p.axle_load_N, float)
            res = [axle_impacts(*wins[name], motion.positions, xa, loads) for name, xa in aux]
            impact = {"energy": np.stack([r[0] for r in res], axis=1), "total": np.array([r[1] for r in res]),
                      "events": np.array([r[2] for r in res])}
        clock_y = np.full((n, len(clock)), np.nan)
        for ci, (name, _, _) in enumerate(clock):
            clock_y[:, ci] = block_average(*wins[name], t0, rate_hz, n)
        acc_y = np.full((n, len(accelerometers)), np.nan)
        for ci, (name, _, _) in enumerate(accelerometers):
            acc_y[:, ci] = block_average(*wins[name], t0, rate_hz, n)
        lay = p.layout
        out.append(PassageData(
            name=str(p.passage), t=t, y=y,
            x_axle=motion.positions(t),
            load_N=np.asarray(p.axle_load_N, float), direction=int(p.direction), speed_mps=float(p.speed_mps),
            axle_vehicle=np.asarray(lay.vehicle_index), axle_in_vehicle=_rank_in_group(lay.vehicle_index),
            files=[_file_at(spans[c.stream], 0.5 * (t0 + t1)) for c in channels],
            vehicle_names=list(lay.vehicle), impact=impact, clock_y=clock_y, acc_y=acc_y,
            clock_files=[_file_at(spans[st], 0.5 * (t0 + t1)) for _, _, st in clock]))
    return LoopData(channels, out, labels, sx, spacing, EI, rate_hz, length, gauge + 0.07,
                    source=str(attrs.get("campaign_id", "")), aux_channels=[a for a, _ in aux],
                    clock_channels=clock, clock_sides=clock_sides, accelerometers=accelerometers)


def _rank_in_group(group):
    g = np.asarray(group)
    out = np.zeros(g.size, int)
    for i in range(1, g.size):
        out[i] = out[i - 1] + 1 if g[i] == g[i - 1] else 0
    return out


def layout_passage(name, t, axle_offsets_m, load_N, direction, speed_mps, t_first_s, n_channels,
                   axle_vehicle=None, file="", x_ref_m=0.0):
    """A :class:`PassageData` with no measurement yet (``y`` NaN) for a train whose
    first axle is above ``x_ref_m`` at ``t_first_s``; axle ``j`` is
    ``axle_offsets_m[j]`` behind it.  Used to build model inputs from a
    known layout (tests, benchmarks, what-if runs)."""
    off = np.asarray(axle_offsets_m, float)
    t_ref = t_first_s + off / speed_mps
    av = np.zeros(off.size, int) if axle_vehicle is None else np.asarray(axle_vehicle, int)
    return PassageData(str(name), np.asarray(t, float), np.full((len(t), n_channels), np.nan),
                       axle_positions(t, t_ref, x_ref_m, direction, speed_mps),
                       np.broadcast_to(np.asarray(load_N, float), off.shape).copy(), int(direction),
                       float(speed_mps), av, _rank_in_group(av), [file] * n_channels)


def paper_channels(labels=("1", "2", "3", "4", "5", "6", "7"), spacing_m=0.6, prefix="SD", sides="LCR",
                   half_width_m=1.0):
    """Channels of the paper's layout: sleeper ``k`` at ``x = -(k-1) spacing``,
    transducers at the left/centre/right (``y = -half_width, 0, +half_width``)."""
    out = []
    for lab in labels:
        k = int(str(lab).rstrip("'"))
        for s in sides:
            y = {"L": -half_width_m, "C": 0.0, "R": half_width_m}[s]
            out.append(ChannelInfo(f"{prefix}{s}{lab}", str(lab), -(k - 1) * spacing_m, y, s, "disp"))
    return out


def from_synth(result, *, rate_hz=100.0, pre_s=1.0, post_s=1.0, margin_m=6.0, true_loads=True) -> LoopData:
    """The loop's inputs straight from an in-memory synthetic campaign
    (:class:`loadshare.synth.generate.SynthResult`), without writing and
    ingesting it: the logs are calibrated with the gains *as written* in
    sensors.csv, the axle times are the generator's true ones and the axle
    loads the true ones (``true_loads``) or the nominal 225.6 kN."""
    from loadshare.loop.track import track_bending_stiffness

    cfg = result.config
    chans = [c for c in result.channels if c.quantity == "displacement"]
    channels = [ChannelInfo(c.name, str(c.sleeper), float(c.x_m), float(c.y_m), str(c.side), str(c.module))
                for c in chans]
    order = sorted(range(len(channels)), key=lambda i: (_sort_key(channels[i].sleeper),
                                                        "LCR".find(channels[i].side), channels[i].name))
    channels = [channels[i] for i in order]
    chans = [chans[i] for i in order]
    labels = sorted({c.sleeper for c in channels}, key=_sort_key)
    sx = np.array([np.mean([c.x_m for c in channels if c.sleeper == s]) for s in labels])
    x_lo, x_hi = sx.min() - margin_m, sx.max() + margin_m
    logs = {}
    for lg in result.logs:
        logs.setdefault(lg["passage"], []).append(lg)
    out = []
    for p in result.passages:
        at = p["axle_times_s"]
        ref = "1" if "1" in at else sorted(at)[0]
        x_ref = float(sx[labels.index(ref)])
        t_ref = np.asarray(at[ref], float)
        v, d = float(p["speed_mps"]), int(p["direction"])
        t0, t1 = passage_window(t_ref, d, v, x_ref, x_lo, x_hi, pre_s, post_s)
        n = int(np.floor((t1 - t0) * rate_hz))
        t = t0 + (np.arange(n) + 0.5) / rate_hz
        y = np.full((n, len(channels)), np.nan)
        files = [""] * len(channels)
        for lg in logs[p["passage"]]:
            tt = lg["t0_s"] + lg["dt_s"] * np.arange(lg["n"])
            for ci, c in enumerate(chans):
                if c.name in lg["channels"]:
                    raw = np.asarray(lg["channels"][c.name], float)
                    y[:, ci] = block_average(tt, (c.gain * raw + c.offset) * 1e-3, t0, rate_hz, n)
                    files[ci] = lg["stem"]
        loads = np.asarray(p["axle_load_kN"], float) * 1e3 if true_loads else np.full(len(t_ref), 225.6e3)
        av = np.asarray(p["axle_vehicle"], int)
        out.append(PassageData(str(p["passage"]), t, y, axle_positions(t, t_ref, x_ref, d, v), loads, d, v, av,
                               _rank_in_group(av), files, list(p.get("vehicles", []))))
    tr = cfg.track
    EI = 2.0 * tr.rail_EI
    return LoopData(channels, out, labels, sx, float(tr.sleeper_spacing_m), EI or track_bending_stiffness("CHN60N"),
                    rate_hz, float(tr.sleeper_length_m), 2.0 * float(tr.rail_seat_y_m),
                    source=str(result.truth.get("campaign_id", "")), loads_known=bool(true_loads))
