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

import numpy as np

import data_schema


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


def window(tree, channel: str, t0: float, t1: float):
    """Samples of ``channel`` with ``t0 <= time <= t1``: (time [s], values [SI])."""
    da = data_schema.signal(tree, channel)
    t = np.asarray(da["time"].values, dtype=float)
    i0, i1 = np.searchsorted(t, [t0, t1], side="left")
    i1 = min(i1 + 1, t.size)
    return t[i0:i1], np.asarray(da[i0:i1].values, dtype=float)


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
