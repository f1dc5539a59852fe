"""Parse a sequence of detected axles into vehicles: global alignment over the manifest's types.

The axles found in a passage (positions ``xi_m`` [m] along the train,
sizes ``amp``) are explained by a sequence of vehicle types from
``campaign.toml``, any number of each in any order (several locomotives,
mixed wagon types, a locomotive at the rear).  The spacing of consecutive
axles is fixed by the vehicles they belong to:

* inside a vehicle of type V: ``p_V[i+1] - p_V[i]`` (its ``axle_positions_m``);
* from the last axle of V to the first of the next vehicle W:
  ``(L_V - o_V - p_V[-1]) + o_W`` (length over couplers ``L``, front
  overhang ``o``).

The alignment is a Viterbi search (dynamic programming over vehicles, no
templates enumerated).  A state is "detected axle m is axle i of a
vehicle of type V"; its cost adds, for each observed spacing ``g`` against
the expected one ``e``,

    ((g - e) / sigma(e))^2,    sigma(e)^2 = sigma0^2 + (eps e)^2          [-]

(``eps`` absorbs the few-per-mille error of the speed found from the lags
before the consist is known), plus ``miss`` for an axle of a vehicle that
no detection explains, and ``extra (amp / amp_ref)^2`` for a detection
left out (small deconvolution side lobes are cheap to leave out, a real
axle is not).  The search returns the vehicles, the detection of each
axle (or -1), and the costs that make the passage's match quality.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from loadshare.ingest.consist import axle_layout


@dataclass
class Alignment:
    """Result of :func:`align` (``None``-free; empty lists when nothing fits).

    ``vehicles`` type names front to back; ``detection`` (n_axles,) index of
    the detected axle explaining each axle of the consist (-1: missed);
    ``unexplained`` indices of detections no axle explains; ``cost`` the
    total cost; ``gap_residual_m`` observed minus expected spacing of each
    pair of consecutive explained axles [m].
    """

    vehicles: list
    detection: np.ndarray
    unexplained: list
    cost: float
    gap_residual_m: np.ndarray = field(default_factory=lambda: np.empty(0))

    @property
    def n_missed(self) -> int:
        return int(np.sum(self.detection < 0))


def consist_text(names) -> str:
    """``["DF4", "DF4", "C70E", "C70E"]`` -> ``"DF4*2+C70E*2"`` (runs of one type compressed)."""
    out = []
    for n in names:
        if out and out[-1][0] == n:
            out[-1][1] += 1
        else:
            out.append([n, 1])
    return "+".join(n if c == 1 else f"{n}*{c}" for n, c in out)


def _gap_cost(g, e, sigma0, eps):
    return (g - e) ** 2 / (sigma0 ** 2 + (eps * e) ** 2)


def align(xi_m, amp, vehicles: dict, *, scales=np.linspace(0.97, 1.03, 7), **kw):
    """Best sequence of ``vehicles`` (name -> :class:`loadshare.ingest.consist.Vehicle`) for the detections.

    ``xi_m`` must be increasing (front of the train first).  The positions
    are tried stretched by each of ``scales`` (a speed error of a few per
    cent before the consist is known stretches the whole train) and the
    cheapest alignment wins.  Returns an :class:`Alignment` (spacing
    residuals in the stretched frame).
    """
    best = None
    for sc in scales:
        al = _align_once(np.asarray(xi_m, float) * sc, amp, vehicles, **kw)
        if best is None or al.cost < best.cost:
            best = al
    return best


def _align_once(xi_m, amp, vehicles: dict, *, sigma0=0.12, eps=0.004, miss=40.0, extra=60.0, max_skip=3):
    xi = np.asarray(xi_m, float)
    amp = np.asarray(amp, float)
    M = xi.size
    names = list(vehicles)
    if M == 0 or not names:
        return Alignment([], np.empty(0, int), list(range(M)), np.inf)
    ref = np.median(np.sort(amp)[M // 2:]) if M else 1.0
    x_cost = extra * (amp / ref) ** 2
    cum_x = np.concatenate([[0.0], np.cumsum(x_cost)])  # skipped detections a..b-1: cum[b]-cum[a]

    pos = {n: np.asarray(vehicles[n].axle_positions_m, float) for n in names}
    tail = {n: vehicles[n].length_m - vehicles[n].front_overhang_m - pos[n][-1] for n in names}
    head = {n: vehicles[n].front_overhang_m for n in names}
    # state index: (vehicle v, axle i)
    states = [(v, i) for v in names for i in range(pos[v].size)]
    sidx = {s: k for k, s in enumerate(states)}
    S = len(states)
    INF = np.inf
    cost = np.full((M, S), INF)
    back = np.full((M, S, 2), -1, dtype=np.int64)  # previous (m, state); (-1, -1) = start
    for m in range(M):
        for v in names:
            k = sidx[(v, 0)]
            cost[m, k] = cum_x[m]  # detections before the first axle are left out
    for m in range(M):
        for k, (v, i) in enumerate(states):
            c0 = cost[m, k]
            if not np.isfinite(c0):
                continue
            n_v = pos[v].size
            for m2 in range(m + 1, min(M, m + 2 + max_skip)):
                g = xi[m2] - xi[m]
                skip = cum_x[m2] - cum_x[m + 1]
                nxt = []
                if i + 1 < n_v:
                    nxt.append(((v, i + 1), pos[v][i + 1] - pos[v][i], 0.0))
                    if i + 2 < n_v:  # one axle of this vehicle not detected
                        nxt.append(((v, i + 2), pos[v][i + 2] - pos[v][i], miss))
                else:
                    for w in names:
                        nxt.append(((w, 0), tail[v] + head[w], 0.0))
                for s2, e, pen in nxt:
                    c = c0 + skip + pen + _gap_cost(g, e, sigma0, eps)
                    k2 = sidx[s2]
                    if c < cost[m2, k2]:
                        cost[m2, k2] = c
                        back[m2, k2] = (m, k)
    # end: the last axle of a vehicle, later detections left out
    best, end = INF, None
    for m in range(M):
        for v in names:
            k = sidx[(v, pos[v].size - 1)]
            c = cost[m, k] + (cum_x[M] - cum_x[m + 1])
            if c < best:
                best, end = c, (m, k)
    if end is None:
        return Alignment([], np.empty(0, int), list(range(M)), np.inf)
    # trace back
    path = []
    m, k = end
    while m >= 0:
        path.append((m, k))
        m, k = back[m, k]
    path.reverse()
    veh, det = [], []
    for m, k in path:
        v, i = states[k]
        if i == 0:
            veh.append(v)
            det.extend([-1] * pos[v].size)
        det[len(det) - pos[v].size + i] = m
    det = np.asarray(det, dtype=np.int64)
    used = set(int(d) for d in det if d >= 0)
    unexplained = [m for m in range(M) if m not in used]
    # spacing residuals of consecutive explained axles
    s = axle_layout(veh, vehicles).relative_to_first_axle()
    ok = np.flatnonzero(det >= 0)
    gr = (xi[det[ok[1:]]] - xi[det[ok[:-1]]]) - (s[ok[1:]] - s[ok[:-1]])
    return Alignment(veh, det, unexplained, float(best), gr)
