"""The residual loop: baseline, residual, cause, added effect, error before and after.

``run_loop(campaign)`` fits the baseline track (linear, uniform support,
quasi-static superposition of every axle over every channel and passage),
diagnoses the residual, then repeatedly fits every candidate effect of
:mod:`loadshare.loop.effects` and accepts the one that is justified both
out of sample (cross-validated over passages) and by an information
criterion with an honest effective sample size
(:mod:`loadshare.loop.selection`), until nothing more is justified.  What
structure remains is localised and reported, never attributed.
"""
from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from loadshare.errors import InputError

from loadshare.loop.baseline import (_dot, alternate_with_loads, fit_baseline, fit_theta, profile_bending_stiffness,
                                     screen_fit, stack)
from loadshare.loop.data import LoopData, from_tree
from loadshare.loop.clocks import combined_offset
from loadshare.loop.diagnostics import MM, diagnose, noise_floor
from loadshare.loop.effects import SleeperStiffness, candidate_library
from loadshare.loop.model import Fit, LoopModel
from loadshare.loop.selection import FoldStates, correlation_length, cross_validate, cv_verdict, delta_bic

__all__ = ["run_loop", "LoopResult", "LoopSettings", "write_json"]


@dataclass
class LoopSettings:
    """Settings of the loop (defaults are the documented method)."""

    rate_hz: float = 100.0
    #: passages used to rank the candidates (evenly spread over the campaign)
    screen_passages: int = 4
    bic_threshold: float = 10.0
    cv_folds: int = 3
    cv_min_gain: float = 0.005
    #: relative RSS reduction below which a candidate is not worth a joint fit
    min_rss_gain: float = 0.002
    top_n: int = 3
    max_rounds: int = 6
    effects: tuple | None = None
    #: the effect must remove this share of the misfit where it acts
    min_local_gain: float = 0.2
    #: ... and explain at least this multiple of the noise floor (RMS) there
    min_explained_noise: float = 1.0
    #: residual RMSE above this multiple of the noise floor is "structure"
    structure_ratio: float = 2.0
    #: support laws at single sleepers are screened at this many sleepers,
    #: those with the largest residual
    hot_sleepers: int = 3
    #: estimate the dynamic wheel load left in the final residual
    #: (:mod:`loadshare.loop.dynamic_load`)
    dynamic_load: bool = True
    #: fit the rails' bending stiffness once the effects are in place
    #: (:func:`loadshare.loop.baseline.profile_bending_stiffness`)
    bending_stiffness: bool = True


@dataclass
class Step:
    effect: object
    params: dict
    intervals: dict
    rmse_after_mm: float
    delta_bic: float
    cv_gain: float
    heldout_rmse_before_mm: float
    heldout_rmse_after_mm: float
    per_sleeper_rmse_mm: dict
    equivalent: list = field(default_factory=list)
    #: why the candidate was tried: the residual's signature where it acts
    why: str = ""
    #: a time offset restated on the rail-seat load clock (``where``,
    #: ``offset_ms``; :func:`loadshare.loop.clocks.referred_time_offset`)
    referred: dict | None = None

    @property
    def where(self) -> dict:
        return dict(self.referred["where"]) if self.referred else dict(self.effect.where)

    @property
    def shown_params(self) -> dict:
        return {"offset_ms": self.referred["offset_ms"]} if self.referred else self.params


@dataclass
class LoopResult:
    """What the loop found (see :meth:`to_json` for the contract)."""

    data: LoopData
    model: LoopModel
    baseline: Fit
    final: Fit
    steps: list
    noise_floor_m: float
    diagnostics_before: dict
    diagnostics_after: dict
    unexplained: list
    sharing: dict
    residuals_before: list
    residuals_after: list
    predictions_before: list
    predictions_after: list
    elapsed_s: float
    rejected: list = field(default_factory=list)
    #: the displacement logs' offsets against the rail-seat load clock
    #: (:func:`loadshare.loop.clocks.refer_clocks`), None without one
    clocks: dict | None = None
    #: the dynamic wheel load in the final residual
    #: (:meth:`loadshare.loop.dynamic_load.DynamicLoad.to_dict` with ``rail_seat_check``)
    dynamic_load: dict | None = None
    #: the rails' fitted bending stiffness
    #: (:func:`loadshare.loop.baseline.profile_bending_stiffness`), None where not fitted
    bending_stiffness: dict | None = None

    @property
    def rmse_before_mm(self) -> float:
        return self.baseline.rmse * MM

    @property
    def rmse_after_effects_mm(self) -> float:
        """RMSE [mm] of the final model's fit: baseline and accepted effects."""
        return self.final.rmse * MM

    @property
    def rmse_after_mm(self) -> float:
        """RMSE [mm] of the whole model: with the dynamic wheel load, the error of
        predicting a transducer left out of its estimate (the in-sample figure
        would flatter a per-sample estimate); without it, the final fit's."""
        if self.dynamic_load and self.dynamic_load.get("rmse_heldout_channel_mm") is not None:
            return float(self.dynamic_load["rmse_heldout_channel_mm"])
        return self.rmse_after_effects_mm

    def verdict(self) -> str:
        """One plain paragraph: which effect, where, how big; what is left."""
        if not self.steps and self.unexplained:
            head = "No effect of the library is justified"
        elif not self.steps:
            head = ("No effect is justified: the baseline track" +
                    (" and a dynamic wheel load explain the data" if self.dynamic_load else " explains the data"))
        else:
            parts = []
            for s in self.steps:
                where = ", ".join(f"{k} {v}" for k, v in s.where.items()) or "the whole track"
                pv = ", ".join(f"{k} = {v:.4g}" for k, v in s.shown_params.items())
                parts.append(f"{s.effect.name} at {where} ({pv})")
            head = "Found: " + "; then ".join(parts)
        tail = (f". RMSE {self.rmse_before_mm:.4f} mm before, {self.rmse_after_effects_mm:.4f} mm after"
                + (" the effects" if self.dynamic_load else "")
                + f"; noise floor {self.noise_floor_m * MM:.4f} mm.")
        eb = self.bending_stiffness or {}
        if eb.get("fitted"):
            lo, hi = eb["factor_interval_95"]
            tail += (f" The rails bend as {eb['factor']:.4f} times their section's EI ({lo:.4f} to {hi:.4f}), "
                     f"{self.model.EI * 1e-6:.2f} MN m^2.")
        referred = [f for f in (self.clocks or {}).get("files", []) if f["significant"]]
        if referred:
            ref = self.clocks["reference"]
            by_stream = {}
            for f in referred:
                by_stream.setdefault(f["stream"], []).append(f)
            parts = []
            for stream, fs in by_stream.items():
                name = fs[0]["file"] if len(fs) == 1 else f"the {len(fs)} files of stream {stream}"
                off, (lo, hi) = combined_offset(fs)
                parts.append(f"{name} {off:+.1f} ms ({lo:+.1f} to {hi:+.1f} ms with the support damping unknown)")
            tail += (f" Against the rail-seat load clock ({', '.join(ref['channels'])}): "
                     + "; ".join(parts) + ".")
        dl = self.dynamic_load
        if dl:
            tail += (f" A dynamic wheel load (per wheel and sample, RMS {100 * dl['rms_b']:.2f} % of the static "
                     f"load in the axle and {100 * dl['rms_e']:.2f} % between its wheels, "
                     f"{100 * dl['fixed_in_space_share']:.0f} % of it repeated by every axle at the same place) predicts a transducer "
                     f"left out of its estimate to {dl['rmse_heldout_channel_mm']:.4f} mm "
                     f"({dl['heldout_over_floor']:.2f} x the noise floor)")
            seats = dl.get("rail_seat_check") or []
            # a load cell that the estimate does not help sees no such force:
            # what the estimate carries there is a misfit or noise, and is said so
            seen = [c for c in seats if c["explained_share"] > 0.1]
            unseen = [c for c in seats if not c["explained_share"] > 0.1]
            if seen:
                tail += (" and " + ", ".join(f"{100 * c['explained_share']:.0f} %" for c in seen)
                         + " of the departure of the rail-seat load" + ("s" if len(seen) > 1 else "")
                         + f" ({', '.join(c['channel'] for c in seen)}) from the static model")
            if unseen:
                tail += ("; the rail-seat load" + ("s" if len(unseen) > 1 else "")
                         + f" ({', '.join(c['channel'] for c in unseen)}) do" + ("" if len(unseen) > 1 else "es")
                         + " not see it (share of the departure explained "
                         + ", ".join(f"{100 * c['explained_share']:.0f} %" for c in unseen)
                         + "): there it is no force on the sleeper")
            tail += "."
        if self.unexplained:
            tail += " Unexplained structure remains: " + "; ".join(
                f"{u['what']}" for u in self.unexplained) + ". No cause is claimed for it."
        return head + tail

    def to_json(self) -> dict:
        acc = []
        referred = {f["file"]: f for f in (self.clocks or {}).get("files", [])}
        for s in self.steps:
            acc.append({"effect": s.effect.name, "where": s.where, "params": s.shown_params,
                        "interval_95": s.intervals, "rmse_after_mm": s.rmse_after_mm,
                        "delta_bic": s.delta_bic, "cv_gain": s.cv_gain,
                        "heldout_rmse_before_mm": s.heldout_rmse_before_mm,
                        "heldout_rmse_after_mm": s.heldout_rmse_after_mm,
                        "per_sleeper_rmse_mm": s.per_sleeper_rmse_mm,
                        "equivalent": s.equivalent, "why": s.why})
            if s.referred:
                acc[-1]["as_fitted"] = {"where": dict(s.effect.where), "params": s.params,
                                        "interval_95": s.intervals,
                                        "note": "restated on the rail-seat load clock"}
                acc[-1]["interval_95"] = {k: [-v[1], -v[0]] for k, v in s.intervals.items()}
                acc[-1]["against_rail_seat_load_clock"] = {"offset_ms": s.referred["against_ms"],
                                                           "range_ms": list(s.referred["range_ms"])}
            elif s.effect.name == "time_offset":
                mine = [f for name, f in referred.items()
                        if name == s.effect.where.get("file") or f["stream"] == s.effect.where.get("stream")]
                if mine:
                    off, span = combined_offset(mine)
                    acc[-1]["against_rail_seat_load_clock"] = {"offset_ms": off, "range_ms": span}
        b = self.baseline.theta
        eb = self.bending_stiffness or {}
        return {
            "campaign": self.data.source,
            "rmse_before_mm": self.rmse_before_mm,
            "rmse_after_mm": self.rmse_after_mm,
            "rmse_after_effects_mm": self.rmse_after_effects_mm,
            "noise_floor_mm": self.noise_floor_m * MM,
            "baseline": {"k_kN_per_mm": float(np.exp(b[0]) * 1e-6),
                         "k_pad_kN_per_mm": float(np.exp(b[1]) * 1e-6),
                         "k_ballast_kN_per_mm": float(1e-6 / (np.exp(-b[0]) - np.exp(-b[1])))
                         if b[1] > b[0] else None,
                         "EI_MN_m2": float(self.data.EI * 1e-6),
                         "c_kN_s_per_m": float(b[2] * 1e-3)},
            "final_baseline": {"k_kN_per_mm": float(np.exp(self.final.theta[0]) * 1e-6),
                               "k_pad_kN_per_mm": float(np.exp(self.final.theta[1]) * 1e-6),
                               "c_kN_s_per_m": float(self.final.theta[2] * 1e-3),
                               "EI_MN_m2": float(self.model.EI * 1e-6),
                               "EI_factor": float(self.model.ei_factor),
                               "EI_fitted": bool(eb.get("fitted", False)),
                               "EI_factor_interval_95": eb.get("factor_interval_95"),
                               "EI_best_factor": eb.get("best_factor", float(self.model.ei_factor)
                                                        if eb.get("fitted") else None),
                               "EI_not_fitted_because": eb.get("reason"),
                               "EI_profile": eb.get("tried")},
            "per_sleeper_rmse_before_mm": self.diagnostics_before["per_sleeper_rmse_mm"],
            "per_sleeper_rmse_after_mm": self.diagnostics_after["per_sleeper_rmse_mm"],
            "accepted": acc,
            "unexplained": self.unexplained,
            "clocks": self.clocks,
            "dynamic_wheel_load": self.dynamic_load,
            "rmse_after_dynamic_load_mm": (self.dynamic_load or {}).get("rmse_heldout_channel_mm"),
            "rejected": self.rejected,
            "sharing": self.sharing,
            "verdict": self.verdict(),
            "n_passages": len(self.data.passages),
            "rate_hz": self.data.rate_hz,
            "correlation_length_samples": self.diagnostics_after.get("correlation_length_samples"),
            "elapsed_s": self.elapsed_s,
        }


def write_json(obj: dict, path) -> Path:
    """Write ``obj`` as JSON atomically (temporary file beside ``path``, then rename); NaN -> null."""
    from loadshare.atomic import write_json as _write

    return _write(path, obj)


def _open(tree_or_path, rate_hz):
    if isinstance(tree_or_path, LoopData):
        return tree_or_path
    tree = tree_or_path
    if isinstance(tree_or_path, (str, os.PathLike)):
        import data_schema

        try:
            tree = data_schema.open_campaign(tree_or_path)
        except ValueError as exc:
            raise InputError(str(exc), file=tree_or_path) from None
    return from_tree(tree, rate_hz=rate_hz)


def _local_gain(model, effects, cur, cand, fj, P):
    """Where the candidate acts (the samples on which it moves the model by
    more than 5 % of its largest change): the share of the current misfit it
    removes there, and the RMS of the misfit it explains [m]."""
    effs = effects + [cand]
    sl = model.layout(effs)[-1]
    th0 = fj.theta.copy()
    th0[sl] = np.asarray(cand.null, float)
    Y1 = model.predict(fj.theta, effs, P)
    Y0 = model.predict(th0, effs, P)
    dmax = max(float(np.max(np.abs(a - b))) for a, b in zip(Y1, Y0))
    if dmax <= 0:
        return 0.0, 0.0
    Rc, _ = model.residuals(cur.theta, effects, P)
    Rn, _ = model.residuals(fj.theta, effs, P)
    old = new = 0.0
    n = 0
    for a, b, rc, rn in zip(Y1, Y0, Rc, Rn):
        m = (np.abs(a - b) > 0.05 * dmax) & np.isfinite(rc)
        old += float(np.sum(rc[m] ** 2))
        new += float(np.sum(rn[m] ** 2))
        n += int(m.sum())
    if old <= 0 or n == 0:
        return 0.0, 0.0
    return 1.0 - new / old, float(np.sqrt(max(old - new, 0.0) / n))


def _intervals(effect, fit, sl, tau, model):
    """95 % intervals of the effect's parameters in report units (delta method)."""
    if fit.cov is None or fit.free is None:
        return {}
    out = {}
    th = fit.theta
    idx = np.arange(sl.start, sl.stop)
    base = effect.report(th[sl], model)
    for j, gi in enumerate(idx):
        if gi not in fit.free:
            continue
        ii = fit.free.index(gi)
        sd = np.sqrt(max(fit.cov[ii, ii], 0.0) * tau)
        for sign in (-1, 1):
            q = th[sl].copy()
            q[j] += sign * 1.96 * sd
            rep = effect.report(q, model)
            for k in rep:
                lo_hi = out.setdefault(k, [base[k], base[k]])
                lo_hi[0] = min(lo_hi[0], rep[k])
                lo_hi[1] = max(lo_hi[1], rep[k])
    return out


def _restate(steps, effects, fit, tau, model):
    """Every accepted step's parameters and intervals again from the final
    ``fit`` (the loads, later effects, the rails' EI and the backward
    elimination move them after a step is accepted); ``tau`` the final
    residual's correlation length [samples]."""
    for s_, e, sl in zip(steps, effects, model.layout(effects)):
        s_.params = e.report(fit.theta[sl], model)
        if fit.cov is not None:
            s_.intervals = _intervals(e, fit, sl, tau, model)


def _hot_sleepers(data, R, n):
    """The ``n`` sleepers whose channels carry the largest residual RMS."""
    allr = np.concatenate(R)
    out = []
    for lab in data.sleeper_labels:
        cols = [i for i, c in enumerate(data.channels) if c.sleeper == lab]
        v = allr[:, cols]
        v = v[np.isfinite(v)]
        out.append((float(np.sqrt(np.mean(v * v))) if v.size else 0.0, lab))
    out.sort(reverse=True)
    return [lab for _, lab in out[:n]]


def _channels_of(model, cand):
    """Channel indices on which a candidate acts directly (its sleeper's, or its own)."""
    d = model.data
    w = cand.where
    if "channel" in w:
        return [model.channel_index(w["channel"])]
    if "sleeper" in w:
        return [i for i, c in enumerate(d.channels) if c.sleeper == w["sleeper"]]
    return list(range(len(d.channels)))


def _reasons(model, data, Rc, screened, rss_s, noise):
    """Why each screened candidate is worth a joint fit: the residual's
    signature where it acts (its channels' RMSE against the median channel
    and the noise floor) and the share of the misfit its screen removes."""
    allr = np.concatenate(Rc)
    ok = np.isfinite(allr)
    rms = np.sqrt(np.where(ok, allr, 0.0).__pow__(2).sum(0) / np.maximum(ok.sum(0), 1))
    med = float(np.median(rms)) if rms.size else np.nan
    out = {}
    for rank, (rss, cand, _) in enumerate(screened, 1):
        ch = _channels_of(model, cand)
        v = float(np.sqrt(np.mean(rms[ch] ** 2)))
        place = ", ".join(f"{k} {x}" for k, x in cand.where.items()) or "the whole track"
        out[cand.key] = (f"screen rank {rank}: removes {100 * (1 - rss / rss_s):.1f} % of the misfit; residual at "
                         f"{place} is {v * MM:.4f} mm RMS ({v / med:.1f} x the median channel, "
                         f"{v / noise:.1f} x the noise floor)")
    return out


def _singled_out_sleeper(model, cand, f):
    """The instrumented sleeper whose factor in a fitted profile stands
    farthest from the profile's median (the place a one-sleeper form of the
    same effect would sit), or None for a form without per-sleeper factors."""
    if not hasattr(cand, "log_factor"):
        return None
    logs = np.asarray(cand.log_factor(f.theta[-cand.n_params:], model))[model.inst_model_idx]
    return model.data.sleeper_labels[int(np.argmax(np.abs(logs - np.median(logs))))]


def _with_place_explanations(model, screened, top_n):
    """The ``top_n`` best screened candidates (the profiles of one effect
    counted once), plus for every sensor-chain
    candidate among them the best track candidate at its channel's sleeper
    (one place effect that explains all of a sleeper's channels is weighed
    against a gain or drift on one of them), and for every many-parameter
    form the best one-parameter form of the same effect and the one at the
    sleeper the form singles out (:func:`_parsimony_penalty` then decides)."""
    # the profiles of one effect (legendre, per sleeper, ...) are one explanation
    # in several shapes: they fill one of the top_n places together, so that they
    # never crowd out another effect
    chosen, families = [], set()
    for item in screened:
        c = item[1]
        profile = "profile" in c.where
        family = (c.name, "profile") if profile else c.key
        if family in families:
            if profile:
                chosen.append(item)
            continue
        if len(families) < top_n:
            families.add(family)
            chosen.append(item)
    keys = {c.key for _, c, _ in chosen}
    # a many-parameter form (a stiffness profile) is weighed against the best
    # one-parameter form of the same effect and against that effect at the one
    # sleeper the profile singles out (one soft sleeper read as a profile)
    for _, cand, f in list(chosen):
        if cand.n_params > 1:
            place = _singled_out_sleeper(model, cand, f)
            simple = [item for item in screened if item[1].name == cand.name and item[1].n_params == 1]
            at_place = [item for item in simple if place is not None and item[1].where.get("sleeper") == place]
            for item in simple[:1] + at_place[:1]:
                if item[1].key not in keys:
                    chosen.append(item)
                    keys.add(item[1].key)
    for _, cand, _ in list(chosen):
        if cand.stage != "channel" or "channel" not in cand.where:
            continue
        lab = model.data.channels[model.channel_index(cand.where["channel"])].sleeper
        for item in screened:
            c2 = item[1]
            if c2.stage in ("support", "stiffness", "damping") and c2.where.get("sleeper") == lab:
                if c2.key not in keys:
                    chosen.append(item)
                    keys.add(c2.key)
                break
    return chosen


def _parsimony_penalty(model, cand, others, threshold, rss=None, min_gain=0.2):
    """A sensor-chain effect on one channel of sleeper ``k`` is ranked behind a
    track effect at ``k``, and a many-parameter form of an effect (a stiffness
    profile) behind its one-parameter forms (one sleeper's stiffness), unless it
    lowers BIC by ``threshold`` more.  ``rss`` (candidate key -> joint-fit
    residual sum of squares): a many-parameter form that does not take
    ``min_gain`` of what its best one-parameter form leaves is ranked behind
    it whatever BIC says (its extra parameters must each carry weight, as an
    effect must where it acts: ``LoopSettings.min_local_gain``)."""
    if cand.n_params > 1:
        simple = [o for o in others if o.name == cand.name and o.n_params == 1]
        if simple and rss is not None and cand.key in rss:
            best = min(rss.get(o.key, np.inf) for o in simple)
            if rss[cand.key] > (1.0 - min_gain) * best:
                return np.inf
        if simple:
            return float(threshold)
    if cand.stage != "channel" or "channel" not in cand.where:
        return 0.0
    lab = model.data.channels[model.channel_index(cand.where["channel"])].sleeper
    if any(o.stage in ("support", "stiffness", "damping") and o.where.get("sleeper") == lab for o in others):
        return float(threshold)
    return 0.0


def _backward_elimination(model, effects, cur, steps, st, states):
    """Take out any accepted effect that the others make redundant: refit the
    model without it (every parameter free) and drop it when BIC no longer
    favours it by ``bic_threshold``; the least justified first, repeated."""
    removed = []
    P = model.data.passages
    while len(effects) >= 2:
        R, _ = model.residuals(cur.theta, effects, P)
        tau = correlation_length(R)
        p_all = LoopModel.N_BASE + sum(e.n_params for e in effects)
        worst = None
        for i, e in enumerate(effects):
            sl = model.layout(effects)[i]
            rest = effects[:i] + effects[i + 1:]
            th = np.delete(cur.theta, np.arange(sl.start, sl.stop))
            f = fit_theta(model, rest, th, list(range(th.size)), P, max_nfev=20, want_cov=True)
            dB = delta_bic(f, cur, p_all - e.n_params, p_all, tau)
            if worst is None or dB > worst[0]:
                worst = (dB, i, f, sl)
        dB, i, f, sl = worst
        if dB < -st.bic_threshold:
            break
        e = effects[i]
        removed.append({"effect": e.name, "where": dict(e.where), "delta_bic": float(dB),
                        "reason": "redundant given the other accepted effects (backward elimination)"})
        effects = effects[:i] + effects[i + 1:]
        steps = steps[:i] + steps[i + 1:]
        states.drop(sl)
        cur = f
    return effects, cur, steps, removed


def run_loop(tree_or_path, settings: LoopSettings | None = None, **kw) -> LoopResult:
    """Run the loop on a campaign (path, ``xarray.DataTree`` or :class:`LoopData`).

    Keyword arguments override fields of :class:`LoopSettings`.
    """
    from loadshare.loop._threads import single_blas_thread

    with single_blas_thread():
        return _run_loop(tree_or_path, settings, **kw)


def _run_loop(tree_or_path, settings, **kw) -> LoopResult:
    t_start = time.perf_counter()
    st = settings or LoopSettings()
    for k, v in kw.items():
        if not hasattr(st, k):
            raise InputError(f"unknown loop setting {k!r}")
        setattr(st, k, v)
    data = _open(tree_or_path, st.rate_hz)
    if len(data.passages) < 2:
        raise InputError("the loop needs at least two passages (it cross-validates over passages)")
    model = LoopModel(data)
    P = data.passages
    base = fit_baseline(model)
    if not data.loads_known:
        # axle loads from the logs are estimates: refine them with the model
        # loads, wheel splits and the track's stiffness share the residual, so
        # they are alternated until the loads settle
        base = alternate_with_loads(model, [], base, [0, 1, 2], rounds=4, iterations=2, max_nfev=40)
    # reference compression of the stiffening law: the baseline's ballast
    # compression under a nominal axle above the middle of the instrumented zone
    s_stat, _ = model.reactions(base.theta, [], [model.x_model[model.inst_model_idx[len(data.sleeper_labels) // 2]]],
                                [225.6e3])
    model.s_ref_m = float(max(np.max(s_stat), 1e-5))
    states = FoldStates(model, st.cv_folds)
    noise = noise_floor(data)
    R0, _ = model.residuals(base.theta, [], P)
    Y0 = model.predict(base.theta, [], P)
    tau0 = correlation_length(R0)
    diag0 = diagnose(data, Y0, R0, tau0)

    effects: list = []
    cur = base
    steps: list = []
    rejected: list = []
    library = candidate_library(model, st.effects)
    for _round in range(st.max_rounds):
        Rc, _ = model.residuals(cur.theta, effects, P)
        tau_c = correlation_length(Rc)
        done = {e.key for e in effects}
        screened = []
        cache: dict = {}
        ns = min(st.screen_passages, len(P))
        Ps = [P[i] for i in np.unique(np.round(np.linspace(0, len(P) - 1, ns)).astype(int))]
        v_s = stack(model.residuals(cur.theta, effects, Ps)[0])
        rss_s = _dot(v_s, v_s)
        sleeper_logs = {}
        profiles = []
        hot = _hot_sleepers(data, Rc, st.hot_sleepers)
        for cand in library:
            if cand.key in done:
                continue
            # where: support laws at one sleeper are screened only where the
            # residual is largest (the stiffness of every sleeper is screened,
            # it also starts the profiles)
            if cand.stage in ("support", "damping") and cand.where.get("sleeper") not in (None, *hot):
                continue
            if hasattr(cand, "start_from_sleepers"):
                profiles.append(cand)
                continue
            f = screen_fit(model, effects, cur.theta, cand, Ps, cache)
            if isinstance(cand, SleeperStiffness):
                sleeper_logs[cand.sleeper] = float(f.theta[-1])
            if 1.0 - f.rss / rss_s > st.min_rss_gain:
                screened.append((f.rss, cand, f))
        for cand in profiles:
            # start from the single sleepers' screens, then a short fit
            a0 = cand.start_from_sleepers([sleeper_logs.get(lab, 0.0) for lab in data.sleeper_labels])
            i0 = cur.theta.size
            f = fit_theta(model, effects + [cand], np.concatenate([cur.theta, a0]),
                          list(range(i0, i0 + cand.n_params)), Ps, max_nfev=4)
            if 1.0 - f.rss / rss_s > st.min_rss_gain:
                screened.append((f.rss, cand, f))
        screened.sort(key=lambda t: t[0])
        why = _reasons(model, data, Rc, screened, rss_s, noise)
        chosen = _with_place_explanations(model, screened, st.top_n)
        joint = []
        for _, cand, f in chosen:
            effs = effects + [cand]
            # base and candidate free, accepted effects held (refitted on acceptance)
            free = list(range(LoopModel.N_BASE)) + list(range(cur.theta.size, f.theta.size))
            fj = fit_theta(model, effs, f.theta, free, P, max_nfev=30, want_cov=True)
            Rj, _ = model.residuals(fj.theta, effs, P)
            tau = max(tau_c, correlation_length(Rj))
            p_old = LoopModel.N_BASE + sum(e.n_params for e in effects)
            dB = delta_bic(cur, fj, p_old, p_old + cand.n_params, tau)
            joint.append((dB, cand, fj, tau))
        # (the candidates listed before sorting: list.sort empties the list while it runs)
        rss_j = {c.key: fj_.rss for _, c, fj_, _ in joint}
        rivals = [c for _, c, _, _ in joint]
        joint.sort(key=lambda t: t[0] + _parsimony_penalty(model, t[1], rivals, st.bic_threshold,
                                                           rss_j, st.min_local_gain))
        accepted = False
        for dB, cand, fj, tau in joint:
            lg, expl = _local_gain(model, effects, cur, cand, fj, P)
            if lg < st.min_local_gain or expl < st.min_explained_noise * noise:
                rejected.append({"effect": cand.name, "where": dict(cand.where), "delta_bic": dB,
                                 "local_gain": lg, "explained_mm": expl * MM, "reason": "too small where it acts"})
                continue
            if dB >= -st.bic_threshold:
                rejected.append({"effect": cand.name, "where": dict(cand.where), "delta_bic": dB,
                                 "reason": "information criterion"})
                continue
            effs = effects + [cand]
            i0 = cur.theta.size
            mc, mn = cross_validate(model, effects, cand, states, k=st.cv_folds)
            ok, gain = cv_verdict(mc, mn, st.cv_min_gain)
            if not ok:
                rejected.append({"effect": cand.name, "where": dict(cand.where), "delta_bic": dB,
                                 "cv_gain": gain, "reason": "cross-validation"})
                continue
            if not data.loads_known:
                # the loads were refined on a model without the effect: they
                # and the model are alternated again until the loads settle
                fj = alternate_with_loads(model, effs, fj, list(range(fj.theta.size)), rounds=6,
                                          iterations=1, max_nfev=30)
            elif effects:
                fj = fit_theta(model, effs, fj.theta, list(range(fj.theta.size)), P, max_nfev=30, want_cov=True)
            sl = model.layout(effs)[-1]
            Rn, _ = model.residuals(fj.theta, effs, P)
            Yn = model.predict(fj.theta, effs, P)
            dn = diagnose(data, Yn, Rn, tau)
            equiv = [{"effect": c2.name, "where": dict(c2.where)} for d2, c2, f2, _ in joint
                     if c2 is not cand and abs(f2.rss - fj.rss) < 1e-3 * fj.rss]
            steps.append(Step(cand, cand.report(fj.theta[sl], model), _intervals(cand, fj, sl, tau, model),
                              fj.rmse * MM, float(dB), gain, float(np.sqrt(mc.mean())) * MM,
                              float(np.sqrt(mn.mean())) * MM, dn["per_sleeper_rmse_mm"], equiv,
                              why.get(cand.key, "")))
            states.accept()
            effects = effs
            cur = fj
            model._fitted_k0 = float(np.exp(fj.theta[0]))
            model._fitted_kpad = float(np.exp(fj.theta[1]))
            accepted = True
            break
        if not accepted:
            break

    bending = None
    varies = [e for e in effects if e.stage == "stiffness"]
    if st.bending_stiffness and not varies:
        bending = {"factor": 1.0, "fitted": False,
                   "reason": "no accepted effect varies the support along the track: there EI and the pad "
                             "trade off, and what a profile finds is the model's error"}
    elif st.bending_stiffness:
        # the effects were chosen on the handbook EI; the rails' own is fitted
        # with them in place, before any of them is weighed against the others
        cur, bending = profile_bending_stiffness(model, effects, cur, loads_known=data.loads_known,
                                                 tau=correlation_length(model.residuals(cur.theta, effects, P)[0]))
    effects, cur, steps, removed = _backward_elimination(model, effects, cur, steps, st, states)
    # each step was reported on the fit it was accepted with; the loads, the
    # later effects and the rails' EI have moved the model since
    model._fitted_k0 = float(np.exp(cur.theta[0]))
    model._fitted_kpad = float(np.exp(cur.theta[1]))
    rejected += removed
    R1, _ = model.residuals(cur.theta, effects, P)
    Y1 = model.predict(cur.theta, effects, P)
    tau1 = correlation_length(R1)
    if steps:
        _restate(steps, effects, cur, tau1, model)
    diag1 = diagnose(data, Y1, R1, tau1)
    from loadshare.loop.report import unexplained_structure, corrected_sharing

    dyn, dyn_diag = None, None
    if st.dynamic_load and np.isfinite(noise) and noise > 0:
        from loadshare.loop.dynamic_load import estimate, rail_seat_check

        est = estimate(model, cur.theta, effects, P, R1, noise)
        dyn = est.to_dict()
        dyn["rail_seat_check"] = rail_seat_check(model, Y1, R1, est)
        if est.rmse_heldout_m <= st.structure_ratio * noise:
            # an axle whose residual the dynamic wheel load carries (a heavy
            # locomotive's larger dynamic force) is explained, and so is what
            # the whole record leaves; an axle it does not carry, or that the
            # impacts point to, still stands out
            dyn_diag = diagnose(data, Y1, [pl.heldout for pl in est.passages], tau1)
    unexplained = unexplained_structure(data, diag1, noise, st.structure_ratio, dynamic_diag=dyn_diag)
    sharing = corrected_sharing(model, base, cur, effects)
    from loadshare.loop.clocks import refer_clocks, referred_time_offset

    clocks = refer_clocks(model, cur.theta, effects, P)
    offsets = [s for s in steps if s.effect.name == "time_offset"]
    if len(offsets) == 1:
        offsets[0].referred = referred_time_offset(offsets[0].effect.where, offsets[0].params["offset_ms"], clocks)
    return LoopResult(data, model, base, cur, steps, noise, diag0, diag1, unexplained, sharing,
                      R0, R1, Y0, Y1, time.perf_counter() - t_start, rejected, clocks, dyn, bending)


from loadshare._callable import make_callable  # noqa: E402

make_callable(__name__)  # loadshare.loop(campaign, **settings) is loadshare.api.loop
