"""Sleeper load-sharing ratios of a campaign (the paper's Section 3, and beyond).

Two estimates of each ratio are given.

**The paper's procedure** (Section 3.1, 3.2):

* single axle: the instant the last axle of the last vehicle is above the
  reference sleeper ``1`` (the instrumented sleeper the train reaches
  first, so that the others trail behind the last axle, where no axle is);
  the zeroed displacement of every sleeper at that instant, averaged over
  passages; Sleepers 2 and 3 mirrored about Sleeper 1 to 2' and 3'; Eq. 2
  with unit weights over 3', 2', 1, 2, 3 (100 %).
* dual axle (the last bogie of the last vehicle): step 1, Wheel B (rear)
  above Sleeper 4 with Wheel A just past Sleeper 1 (30 mm for a 1.83 m
  bogie over 0.6 m sleepers); step 2, Wheel A above Sleeper 1 with Wheel B
  just past Sleeper 4.  Sleepers 1-6 from step 1, and 5, 6 of step 2
  mirrored about the bogie centre to 5', 6'; Eq. 2 normalised to 200 %.

**From every axle of every passage** (the reported ``ratio_pct``): the
displacement influence line ``g(xi)`` per unit axle load is deconvolved
from every sample of every passage (:mod:`loadshare.sharing.influence`), so
neighbouring axles are separated instead of mixed in.  Single axle:
``beta_m = 100 g(m a) / sum_m g(m a)`` for ``m = -2..2`` (``a`` the sleeper
spacing).  Dual axle: the superposition ``g(x - x_A) + g(x - x_B)`` in the
paper's two configurations, combined as the paper does.  The direct
estimate from every two-axle bogie (the paper's procedure applied to all
bogies, not only the last) is given beside it.

Intervals: 95 % percentile bootstrap over passages (a passage is the unit
of independent repetition; samples inside one passage stay together).

Conventions: displacement in m inside, zeroed against each passage's own
quiet data (the median of the samples with no axle within
``lead_margin_m`` of the sleeper, before and after the train); optional zero-phase Butterworth
low-pass before sampling.  Positions ``x_m`` in the output are offsets
from the loaded sleeper (m, positive behind the load).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

import data_schema

from loadshare.sharing import ratios as R
from loadshare.errors import InputError
from loadshare.sharing.influence import PassageSamples, fit_influence, lowpass_zero_phase
from loadshare.passages.finder import Passage, get_passages
from loadshare.passages.sleepers import sleeper_channels, sleeper_displacement, window
from loadshare.sharing.chain import ShareChain, register_step

SINGLE_LABELS = ["3'", "2'", "1", "2", "3"]
DUAL_LABELS = ["6'", "5'", "1", "2", "3", "4", "5", "6"]


@dataclass
class ShareConfig:
    """Processing choices (all recorded in the output)."""

    lowpass_hz: float | None = 40.0  #: zero-phase low-pass cutoff before sampling [Hz]
    lead_margin_m: float = 3.0  #: a sample is quiet when no axle is this close to the sleeper [m]
    threshold_pct: float = 5.0  #: main-sleeper threshold of the reduction [%]
    n_boot: int = 1000
    ci: float = 95.0
    seed: int = 0
    fit_step_m: float = 0.1  #: node spacing of the influence line [m]
    fit_half_width_m: float = 4.0
    decimate_to_hz: float = 250.0  #: sampling of the deconvolution rows [Hz]


@dataclass
class PassageData:
    """Zeroed, filtered sleeper displacement of one passage, on each sleeper's own clock."""

    passage: Passage
    t: list  # per sleeper
    w: list  # per sleeper [m]
    applied: list = field(default_factory=list)

    def at(self, k, time_s):
        return float(np.interp(time_s, self.t[k], self.w[k], left=np.nan, right=np.nan))


def passage_data(tree, p: Passage, sleepers, cfg: ShareConfig) -> PassageData:
    """Cut, zero and filter the displacement of every sleeper for passage ``p``."""
    applied = []
    ts, ws = [], []
    for k, s in enumerate(sleepers):
        t, w = sleeper_displacement(tree, s, p.t_start_s, p.t_end_s)
        if t.size < 10:
            ts.append(t)
            ws.append(w)
            continue
        fs = 1.0 / float(np.median(np.diff(t)))
        # quiet: no axle within the margin of this sleeper (before and after the train)
        m = np.min(np.abs(p.axle_xi(t, p.axle_time_s[:, k])), axis=1) > cfg.lead_margin_m
        if m.sum() < max(5, int(0.1 * fs)):
            m = t < t[0] + 0.1 * (t[-1] - t[0])
            note = "lead-in shorter than 0.1 s: zeroed on the first 10 % of the window"
            if note not in applied:
                applied.append(note)
        base = np.nanmedian(w[m]) if np.isfinite(w[m]).any() else 0.0
        w = w - base
        if cfg.lowpass_hz:
            w = lowpass_zero_phase(w, fs, cfg.lowpass_hz)
        ts.append(t)
        ws.append(w)
    applied.insert(0, f"zeroed on the median of the quiet data (no axle within {cfg.lead_margin_m} m of the sleeper)")
    if cfg.lowpass_hz:
        applied.insert(1, f"zero-phase Butterworth low-pass, order 4, {cfg.lowpass_hz:g} Hz (forward-backward)")
    return PassageData(p, ts, ws, applied)


def _samples(pd_: PassageData, sleepers, cfg: ShareConfig) -> PassageSamples:
    p = pd_.passage
    xi_list, y_list = [], []
    for k, s in enumerate(sleepers):
        t, w = pd_.t[k], pd_.w[k]
        if t.size < 2:
            xi_list.append(np.zeros((0, p.layout.n_axles)))
            y_list.append(np.zeros(0))
            continue
        fs = 1.0 / float(np.median(np.diff(t)))
        step = max(1, int(round(fs / cfg.decimate_to_hz)))
        tt, yy = t[::step], w[::step]
        xi = p.axle_xi(tt, p.axle_time_s[:, k])
        xi_list.append(xi)
        y_list.append(yy)
    first = p.layout.vehicle_index == 0
    return PassageSamples(p.passage, xi_list, y_list, np.asarray(p.axle_load_N, dtype=float),
                          first, np.asarray(p.layout.load_N, dtype=float))


def _trailing_index(p: Passage, spacing):
    """Map trailing-distance steps m = 0, 1, ... to sleeper column indices (or -1)."""
    x = p.sleeper_x_m
    ref = int(np.nanargmax(p.direction * x))
    behind = p.direction * (x[ref] - x)  # >= 0 for sleepers trailing the reference
    steps = np.round(behind / spacing)
    idx = {}
    for k, (b, m) in enumerate(zip(behind, steps)):
        if np.isfinite(b) and abs(b - m * spacing) < 0.2 * spacing:
            idx[int(m)] = k
    return ref, idx


def _paper_single(data: list[PassageData], spacing):
    """Per passage: zeroed D at sleepers 1, 2, 3 when the last axle is above Sleeper 1."""
    rows = []
    for d in data:
        p = d.passage
        ref, idx = _trailing_index(p, spacing)
        if not all(m in idx for m in (0, 1, 2)):
            continue
        t_star = p.axle_time_s[-1, ref]
        D = [d.at(idx[m], t_star) for m in (0, 1, 2)]
        rows.append([D[2], D[1], D[0], D[1], D[2]])
    return np.array(rows)


def _bogies(p: Passage):
    """Two-axle bogies of a passage: list of (front axle, rear axle)."""
    out = []
    b = p.layout.bogie
    for g in np.unique(b):
        ax = np.flatnonzero(b == g)
        if ax.size == 2:
            out.append((int(ax[0]), int(ax[1])))
    return out


def _dual_rows(d: PassageData, spacing, which="last"):
    p = d.passage
    ref, idx = _trailing_index(p, spacing)
    if not all(m in idx for m in range(6)):
        return []
    bogies = _bogies(p)
    if which == "last":
        bogies = bogies[-1:] if bogies and bogies[-1][1] == p.layout.n_axles - 1 else []
    rows = []
    for A, B in bogies:
        t1 = p.axle_time_s[B, idx[3]]  # step 1: Wheel B above Sleeper 4
        t2 = p.axle_time_s[A, ref]  # step 2: Wheel A above Sleeper 1
        s1 = [d.at(idx[m], t1) for m in range(6)]
        s2 = [d.at(idx[m], t2) for m in (4, 5)]
        rows.append([s2[1], s2[0], *s1])
    return rows


def _ratio_block(labels, est, boot, cfg, total, x_m):
    """The JSON block of one ratio profile."""
    red = R.reduce_main_sleepers(labels, est, threshold=cfg.threshold_pct, total=total)
    return {
        "sleepers": list(labels),
        "x_m": [float(v) for v in x_m],
        "ratio_pct": [float(v) for v in est],
        "ci95_pct": [[float(a), float(b)] for a, b in zip(boot.low, boot.high)],
        "reduced": red.string,
        "reduced_sleepers": red.labels,
        "reduced_pct": [float(v) for v in red.rounded],
    }


def _g_at(line, g, xi):
    return np.interp(xi, line.nodes_m, g, left=0.0, right=0.0)


def _single_from_g(line, g, spacing):
    D = _g_at(line, g, np.array([-2, -1, 0, 1, 2]) * spacing)
    return R.sharing_ratios(D, total=100.0)


def _dual_from_g(line, g, spacing, bogie_m):
    """Dual-axle ratios of one static bogie: Wheel A above Sleeper 1, Wheel B ``bogie_m`` behind it.

    Sleeper ``k`` at ``x_k`` (``6'``, ``5'`` ahead of A at ``-2, -1`` spacings, ``1..6`` at
    ``0..5`` spacings) carries ``D_k = g(x_k) + g(x_k - b)`` (superposition, Eq. 2 over the
    eight sleepers, 200 % in total).  The paper's two instants (Wheel B above Sleeper 4, then
    Wheel A above Sleeper 1) are reported beside it as ``paper``; they differ from this one by
    the 0.03 m by which a 1.83 m bogie misses three 0.6 m bays.
    """
    x = np.array([-2, -1, 0, 1, 2, 3, 4, 5]) * spacing
    D = _g_at(line, g, x) + _g_at(line, g, x - bogie_m)
    return R.sharing_ratios(D, total=200.0)


def _finite_or_none(v):
    return round(float(v), 4) if v is not None and np.isfinite(v) else None


@dataclass
class ShareResult:
    """Everything ``loadshare share`` reports; ``to_json()`` is the documented contract."""

    single: dict
    dual: dict
    passages: list
    applied: list
    influence: object
    data: list
    rail_seat: list
    models: dict
    config: ShareConfig
    boot: dict = field(default_factory=dict)  #: key -> ratios.BootstrapResult of ``ratio_pct``
    left_out: list = field(default_factory=list)  #: passages the manifest's vehicles do not explain
    sleepers: list = field(default_factory=list)  #: the instrumented sleepers' channels, in the data's order
    spacing_m: float = 0.6  #: sleeper spacing of the campaign [m]
    chain: ShareChain | None = None  #: the steps that made this result

    def to_json(self) -> dict:
        return {
            "single": self.single,
            "dual": self.dual,
            "n_passages": len(self.passages),
            "passages": [{"passage": p.passage, "direction": p.direction,
                          "speed_kmh": round(p.speed_kmh, 2),
                          "speed_kmh_crew": None if not np.isfinite(p.speed_kmh_crew) else p.speed_kmh_crew,
                          "accel_mps2": round(float(getattr(p, "accel_mps2", 0.0)), 4),
                          "match_quality": _finite_or_none(getattr(p, "match_quality", float("nan"))),
                          "consist": p.consist, "source": p.source, "notes": p.notes}
                         for p in self.passages],
            "left_out": self.left_out,
            "filtered": self.applied,
            "rail_seat_check": self.rail_seat,
            "models": self.models,
            "units": {"ratio_pct": "percent of the axle load (single) or of one axle load per wheel pair, 200 % for two axles (dual)",
                      "x_m": "m, offset from the loaded sleeper, positive behind the load"},
        }


class Ratios(NamedTuple):
    """What the ratios step gives: the single and dual JSON blocks and the
    bootstrap replicates behind their ``ratio_pct``."""

    single: dict
    dual: dict
    boot: dict


def compute_sharing(tree, cfg: ShareConfig | None = None, passages=None, *,
                    chain: ShareChain | None = None) -> ShareResult:
    """Single and dual axle sharing ratios with bootstrap intervals over passages.

    ``chain`` chooses the steps (:class:`~loadshare.sharing.chain.ShareChain`:
    zero and filter, influence line, ratios, rail-seat check, models, each by
    name or as a callable, and the models step's estimators); by default the
    documented method.
    """
    cfg = cfg or ShareConfig()
    chain = chain or ShareChain()
    passages = passages if passages is not None else get_passages(tree)
    left_out = [p.passage for p in passages if getattr(p, "status", "ok") != "ok"]
    passages = [p for p in passages if getattr(p, "status", "ok") == "ok"]
    if len(passages) < 2:
        raise InputError(f"sharing ratios need at least 2 passages with intervals; the campaign has {len(passages)}")
    res = ShareResult({}, {}, passages, [], None, [], [], {}, cfg,
                      left_out=[{"passage": pid, "why": "the manifest's vehicles do not explain the axles found"}
                                for pid in left_out],
                      sleepers=sleeper_channels(tree), spacing_m=float(tree.attrs.get("track_sleeper_spacing_m", 0.6)),
                      chain=chain)
    steps = chain.resolved()
    res.data = steps["zero_filter"](tree, res)
    res.influence = steps["influence"](tree, res)
    res.single, res.dual, res.boot = steps["ratios"](tree, res)
    res.applied = list(res.data[0].applied) if res.data else []
    if left_out:
        res.applied.append(f"left out, the manifest's vehicles do not explain their axles: {', '.join(left_out)}")
    res.rail_seat = steps["rail_seat"](tree, res)
    res.models = steps["models"](tree, res, chain.estimators)
    return res


@register_step("zero_filter", "default")
def zero_and_filter(tree, res: ShareResult) -> list[PassageData]:
    """Each passage's sleeper displacement zeroed on its quiet data and low-passed (:func:`passage_data`)."""
    return [passage_data(tree, p, res.sleepers, res.config) for p in res.passages]


@register_step("influence", "default")
def deconvolved_influence(tree, res: ShareResult):
    """The displacement influence line per unit axle load, deconvolved from every
    decimated sample of every passage (:func:`~loadshare.sharing.influence.fit_influence`)."""
    cfg = res.config
    samples = [_samples(d, res.sleepers, cfg) for d in res.data]
    return fit_influence(samples, half_width_m=cfg.fit_half_width_m, step_m=cfg.fit_step_m)


@register_step("ratios", "default")
def sharing_ratios(tree, res: ShareResult) -> Ratios:
    """Single and dual axle ratios from the influence line, beside the paper's
    procedure and the direct estimate from every bogie, each with its bootstrap."""
    cfg, line, data, passages, spacing = res.config, res.influence, res.data, res.passages, res.spacing_m
    P = len(passages)
    rng_seed = cfg.seed

    def boot_of(stat):
        return R.bootstrap_ci(list(range(P)), lambda idx: stat(np.bincount(idx, minlength=P)),
                              n_boot=cfg.n_boot, ci=cfg.ci, seed=rng_seed)

    # ---- single axle
    est_single = _single_from_g(line, line.g, spacing)
    b_single = boot_of(lambda w: _single_from_g(line, line.solve(w), spacing))
    x_single = np.array([-2, -1, 0, 1, 2]) * spacing
    single = _ratio_block(SINGLE_LABELS, est_single, b_single, cfg, 100.0, x_single)
    single["method"] = "influence line deconvolved from every axle of every passage"
    paper_rows = _paper_single(data, spacing)
    if len(paper_rows) >= 2:
        stat = lambda rows: R.sharing_ratios(np.nanmean(np.asarray(rows), axis=0))
        bp = R.bootstrap_ci(paper_rows, stat, n_boot=cfg.n_boot, ci=cfg.ci, seed=rng_seed)
        single["paper"] = _ratio_block(SINGLE_LABELS, stat(paper_rows), bp, cfg, 100.0, x_single)
        single["paper"]["method"] = "last axle of the last vehicle above Sleeper 1, mirrored (paper Sec. 3.1)"
        single["paper"]["n_passages"] = int(len(paper_rows))

    # ---- dual axle
    bogie_m = _bogie_spacing(passages)
    x_dual = np.array([-1.2, -0.6, 0, 0.6, 1.2, 1.8, 2.4, 3.0]) * (spacing / 0.6)
    dual = {"bogie_spacing_m": bogie_m}
    boots = {"single": b_single}
    if bogie_m is not None:
        est_dual = _dual_from_g(line, line.g, spacing, bogie_m)
        b_dual = boot_of(lambda w: _dual_from_g(line, line.solve(w), spacing, bogie_m))
        boots["dual"] = b_dual
        dual.update(_ratio_block(DUAL_LABELS, est_dual, b_dual, cfg, 200.0, x_dual))
        dual["method"] = "influence line superposed for one bogie, Wheel A above Sleeper 1 and Wheel B behind it"
        for which, key, text in (("last", "paper", "last bogie of the last vehicle, two steps (paper Sec. 3.2)"),
                                 ("all", "direct", "paper's two steps applied to every two-axle bogie")):
            per_passage = [np.array(_dual_rows(d, spacing, which)) for d in data]
            per_passage = [r for r in per_passage if r.size]
            if len(per_passage) >= 2:
                stat = lambda lst: R.sharing_ratios(np.nanmean(np.vstack(lst), axis=0), total=200.0)
                bd = R.bootstrap_ci(per_passage, stat, n_boot=cfg.n_boot, ci=cfg.ci, seed=rng_seed)
                dual[key] = _ratio_block(DUAL_LABELS, stat(per_passage), bd, cfg, 200.0, x_dual)
                dual[key]["method"] = text
                dual[key]["n_bogies"] = int(sum(len(r) for r in per_passage))
    return Ratios(single, dual, boots)


@register_step("models", "default")
def track_models(tree, res: ShareResult, estimators) -> dict:
    """The estimators fitted to the ratios or to the passages (:func:`~loadshare.models.track_models.fit_models`)."""
    from loadshare.models.track_models import fit_models  # models come after sharing: imported when used

    return fit_models(tree, res, estimators)


def _bogie_spacing(passages):
    vals = []
    for p in passages:
        s = p.layout.relative_to_first_axle()
        for A, B in _bogies(p):
            vals.append(s[B] - s[A])
    return float(np.median(vals)) if vals else None


@register_step("rail_seat", "default")
def rail_seat_step(tree, res: ShareResult) -> list:
    """The rail-seat check of :func:`rail_seat_check` on the result's sleepers."""
    return rail_seat_check(tree, res, res.sleepers)


def rail_seat_check(tree, res: ShareResult, sleepers) -> list:
    """Rail-seat load share measured directly vs the share from displacements.

    For a sleeper with rail-seat load channels, the load influence line
    ``h(xi)`` [N per N of axle load] is deconvolved like ``g`` with the axle
    loads found from the displacements.  A rail seat carries half the axle
    (one wheel), so its measured share of the wheel load under an axle above
    the sleeper is ``2 h(0)``; the displacement estimate is ``beta_1 / 100``.
    """
    sens = data_schema.sensors_frame(tree)
    loads = sens[sens["quantity"] == "rail_seat_load"]
    if loads.empty:
        return []
    beta1 = res.single["ratio_pct"][SINGLE_LABELS.index("1")] / 100.0
    out = []
    for ch, row in loads.iterrows():
        if str(row.get("status", "ok")) == "dead":
            continue
        samples = []
        for d, fitted_loads in zip(res.data, res.influence.loads_N):
            p = d.passage
            t, q = window(tree, ch, p.t_start_s, p.t_end_s)
            if t.size < 10:
                continue
            x = float(row["x_m"])
            t_x = p.axle_times_at(x)
            m = np.min(np.abs(p.axle_xi(t, t_x)), axis=1) > res.config.lead_margin_m
            q = q - (np.nanmedian(q[m]) if m.sum() > 5 else 0.0)
            fs = 1.0 / float(np.median(np.diff(t)))
            if res.config.lowpass_hz:
                q = lowpass_zero_phase(q, fs, res.config.lowpass_hz)
            step = max(1, int(round(fs / res.config.decimate_to_hz)))
            t, q = t[::step], q[::step]
            xi = p.axle_xi(t, t_x)
            first = p.layout.vehicle_index == 0
            samples.append(PassageSamples(p.passage, [xi], [q], fitted_loads, first, p.layout.load_N))
        if len(samples) < 1:
            continue
        h = fit_influence(samples, half_width_m=res.config.fit_half_width_m, step_m=res.config.fit_step_m,
                          fit_loads=False)
        direct = 2.0 * float(h(0.0))
        out.append({"channel": str(ch), "sleeper": str(row["sleeper"]), "side": str(row["side"]),
                    "share_direct_pct": 100 * direct, "share_from_displacement_pct": 100 * beta1,
                    "difference_pct": 100 * (direct - beta1),
                    "peak_rail_seat_load_kN_per_100kN_axle": 100.0 * float(np.max(h.g))})
    return out


def compare(a: ShareResult, b: ShareResult) -> dict:
    """The paper's "Difference" rows (B minus A) for single and dual, with 95 % intervals.

    The two campaigns are independent samples, so the interval comes from
    the replicate-by-replicate difference of their bootstraps
    (:func:`loadshare.sharing.ratios.difference_row`); both need the same ``n_boot``.
    """
    out = {}
    for key in ("single", "dual"):
        if key not in a.boot or key not in b.boot:
            continue
        d = R.difference_row(a.boot[key], b.boot[key])
        out[key] = {"sleepers": getattr(a, key)["sleepers"],
                    "difference_pct": [float(v) for v in d.estimate],
                    "ci95_pct": [[float(x), float(y)] for x, y in zip(d.low, d.high)]}
    return out
