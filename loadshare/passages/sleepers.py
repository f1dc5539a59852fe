"""Sleeper displacement from its transducers.

Each instrumented sleeper carries up to three displacement transducers: at
the left rail seat (``L``), the sleeper centre (``C``) and the right rail
seat (``R``).  The sleeper displacement used for load sharing is the
**rail-seat mean**

    w_s(t) = (w_L(t) + w_R(t)) / 2            [m, positive downward]

which, for a rigid sleeper in heave and roll, is the heave under the track
centre line and is free of roll.  When one rail-seat transducer is dead the
other one alone is used; when both are, the centre transducer is used.  The
centre transducer is always kept for diagnostics (a centre-bound or
hanging sleeper shows up as a centre reading that departs from the
rail-seat mean).  Which rule was applied is returned with the signal.
"""
from __future__ import annotations

from dataclasses import dataclass

import weakref

import numpy as np

import data_schema
from data_schema.layout import SENSORS

#: one time sample in this many is kept per stream to find where a window starts: the
#: file's chunk length, so that a window reads about one chunk of time more than it needs
LOOKUP_STEP = 1 << 18
_lookups: dict = {}  # id(tree) -> lookups, dropped with the tree (a DataTree is not hashable)


@dataclass(frozen=True)
class SleeperChannels:
    """The displacement channels of one sleeper (``None`` where absent or dead)."""

    label: str
    x_m: float
    left: str | None
    centre: str | None
    right: str | None

    @property
    def rule(self) -> str:
        if self.left and self.right:
            return "rail-seat mean (L+R)/2"
        if self.left or self.right:
            return f"single rail seat ({'L' if self.left else 'R'})"
        if self.centre:
            return "sleeper centre (C)"
        return "none"

    @property
    def used(self) -> list[str]:
        if self.left and self.right:
            return [self.left, self.right]
        if self.left or self.right:
            return [self.left or self.right]
        return [self.centre] if self.centre else []


def _sort_key(label: str):
    base = label.rstrip("'")
    try:
        return (0, float(base), len(label) - len(base))
    except ValueError:
        return (1, label, 0)


def sleeper_channels(tree) -> list[SleeperChannels]:
    """Displacement channels per instrumented sleeper, sorted by label.

    Dead transducers (``status == 'dead'`` in ``/sensors``) are left out.
    """
    sensors = data_schema.sensors_frame(tree)
    disp = sensors[sensors["quantity"] == "displacement"]
    out = []
    for label, grp in disp.groupby("sleeper", sort=False):
        ok = grp[grp["status"] != "dead"] if "status" in grp else grp
        pick = {}
        for side in ("L", "C", "R"):
            rows = ok[ok["side"] == side]
            pick[side] = str(rows.index[0]) if len(rows) else None
        x = float(np.nanmean(grp["x_m"].to_numpy(float)))
        out.append(SleeperChannels(str(label), x, pick["L"], pick["C"], pick["R"]))
    out.sort(key=lambda s: _sort_key(s.label))
    return out


def _coarse_times(tree, channel, da):
    """Every ``LOOKUP_STEP``-th time of the stream of ``channel`` (read once per tree and stream)."""
    per_tree = _lookups.get(id(tree))
    if per_tree is None:
        per_tree = _lookups[id(tree)] = {}
        weakref.finalize(tree, _lookups.pop, id(tree), None)
    if "streams" not in per_tree:
        sensors = tree[SENSORS].ds
        per_tree["streams"] = dict(zip((str(c) for c in sensors["channel"].values),
                                       (str(s) for s in sensors["stream"].values)))
    key = per_tree["streams"][channel]
    if key not in per_tree:
        per_tree[key] = np.asarray(da["time"][::LOOKUP_STEP].values, dtype=float)
    return per_tree[key]


def window(tree, channel: str, t0: float, t1: float):
    """Samples of ``channel`` with ``t0 <= time <= t1`` and the first sample after:
    (time [s], values [SI]).

    Only the window is read: where the time coordinate is not held in memory
    (``open_campaign(..., time_index=False)``) the window is found from a
    coarse lookup of one time in ``LOOKUP_STEP``, then within the chunks it
    spans, so memory follows the window and not the campaign.
    """
    da = data_schema.signal(tree, channel)
    n = da.sizes["time"]
    if "time" in da.xindexes:
        t_all = np.asarray(da["time"].values, dtype=float)
        j0, j1 = 0, n
    else:
        coarse = _coarse_times(tree, channel, da)
        j0 = max(0, int(np.searchsorted(coarse, t0, side="left")) - 1) * LOOKUP_STEP
        j1 = min(n, int(np.searchsorted(coarse, t1, side="right")) * LOOKUP_STEP + 1)
        t_all = np.asarray(da["time"][j0:j1].values, dtype=float)
    i0, i1 = np.searchsorted(t_all, [t0, t1], side="left")
    i1 = min(i1 + 1, t_all.size)
    return t_all[i0:i1], np.asarray(da[j0 + i0:j0 + i1].values, dtype=float)


def sleeper_displacement(tree, sleeper: SleeperChannels, t0: float, t1: float):
    """Sleeper displacement by the documented rule over ``[t0, t1]``.

    Returns ``(time_s, w_m)``; both rail seats are put on the time base of the
    first one (linear interpolation, only when the two differ).
    """
    chans = sleeper.used
    if not chans:
        return np.empty(0), np.empty(0)
    t, w = window(tree, chans[0], t0, t1)
    if len(chans) == 2:
        t2, w2 = window(tree, chans[1], t0, t1)
        if t2.shape != t.shape or not np.array_equal(t2, t):
            w2 = np.interp(t, t2, w2, left=np.nan, right=np.nan)
        w = 0.5 * (w + w2)
    return t, w
