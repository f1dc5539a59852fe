"""Which effect is justified: cross-validation over passages and an honest BIC.

Effective sample size.  Residual samples are autocorrelated (the residual
of a misfit lives on the influence-line length, hundreds of samples), so
the number of independent samples is

    n_eff = N / tau,    tau = 1 + 2 sum_{k>=1} rho_k                  (1)

the integrated autocorrelation time of the residual (summed until the
autocorrelation first drops below 0.05), averaged over channels and
passages, taken from the *worse* of the two models compared (fewer
independent samples, the conservative side).

Information criterion for Gaussian residuals with ``p`` free parameters:

    BIC = n_eff ln(RSS / N) + p ln(n_eff)                              (2)

and a candidate must lower it by more than ``bic_threshold`` (10: "very
strong" on Kass and Raftery's scale).

Cross-validation: the passages are split into ``k`` folds; the candidate
and the current model are both fitted on the other folds (base and
candidate parameters free, accepted effects held) and scored on the
held-out one, with the channel zero levels from the training passages.
Every fold keeps its own current model, built from its training passages
alone (its own baseline scan, each accepted effect from its own screen),
so no parameter and no starting point of a fold has seen its held-out
passages.
The candidate must lower the held-out mean squared error in at least
``ceil(2k/3)`` folds and on average by ``cv_min_gain`` (relative).
"""
from __future__ import annotations

import math

import numpy as np

from loadshare.loop.baseline import _dot, fit_theta, stack

LOOP_N_BASE = 3


def integrated_time(r: np.ndarray, max_lag: int = 400, floor: float = 0.05) -> float:
    """Integrated autocorrelation time of one residual series [samples], Eq. (1)."""
    x = r[np.isfinite(r)]
    if x.size < 8:
        return 1.0
    x = x - x.mean()
    v = x @ x
    if v <= 0:
        return 1.0
    n = x.size
    m = min(max_lag, n // 4)
    f = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[: m + 1] / v
    tau = 1.0
    for k in range(1, m + 1):
        if ac[k] < floor:
            break
        tau += 2.0 * ac[k]
    return float(tau)


def correlation_length(R) -> float:
    """Sample-weighted mean integrated time over channels and passages."""
    num = den = 0.0
    for r in R:
        for c in range(r.shape[1]):
            n = np.isfinite(r[:, c]).sum()
            if n:
                num += n * integrated_time(r[:, c])
                den += n
    return num / den if den else 1.0


def bic(rss: float, n: int, p: int, tau: float) -> float:
    """Eq. (2) with ``n_eff = n / tau``."""
    ne = max(n / max(tau, 1.0), 2.0)
    return ne * math.log(max(rss, 1e-300) / n) + p * math.log(ne)


def delta_bic(fit_old, fit_new, p_old: int, p_new: int, tau: float) -> float:
    """``BIC_new - BIC_old`` at a common ``tau`` (negative favours the new model)."""
    return bic(fit_new.rss, fit_new.n, p_new, tau) - bic(fit_old.rss, fit_old.n, p_old, tau)


def folds(n_passages: int, k: int = 4) -> list[np.ndarray]:
    """Held-out passage indices of ``k`` interleaved folds (k <= n)."""
    k = max(2, min(k, n_passages))
    return [np.arange(i, n_passages, k) for i in range(k)]


def heldout_mse(model, effects, theta, train, test):
    """Mean squared held-out residual, zero levels from the training passages."""
    R, off = model.residuals(theta, effects, train)
    Rt, _ = model.residuals(theta, effects, test, offsets=off)
    v = stack(Rt)
    return _dot(v, v) / max(v.size, 1)


def _mask_channels(p, keep):
    from dataclasses import replace

    y = p.y.copy()
    y[:, ~keep] = np.nan
    return replace(p, y=y)


def _channel_folds(model, passage_idx, k):
    """Train/test passage lists for an effect that touches one passage only:
    its channels are split into ``k`` interleaved groups (the other passages
    always train)."""
    P = model.data.passages
    nc = model.n_channels
    out = []
    for g in range(min(k, nc)):
        test_ch = np.zeros(nc, bool)
        test_ch[g::k] = True
        train = [(_mask_channels(p, ~test_ch) if i in passage_idx else p) for i, p in enumerate(P)]
        test = [_mask_channels(P[i], test_ch) for i in passage_idx]
        out.append((train, test))
    return out


class FoldStates:
    """The passage folds of a run and, per fold, the current model fitted on
    that fold's training passages alone (baseline from its own coarse scan,
    every accepted effect from its own screen and fit), so that no held-out
    passage ever informs a parameter or a starting point of its fold."""

    def __init__(self, model, k=3):
        n = len(model.data.passages)
        self.splits = []
        for test_idx in folds(n, k):
            train_idx = np.setdiff1d(np.arange(n), test_idx)
            self.splits.append((list(train_idx), list(test_idx)))
        self.theta = [None] * len(self.splits)
        self.pending = [None] * len(self.splits)

    def passages(self, model, i):
        P = model.data.passages
        tr, te = self.splits[i]
        return [P[j] for j in tr], [P[j] for j in te]

    def current(self, model, effects, i):
        if self.theta[i] is None:
            train, _ = self.passages(model, i)
            self.theta[i] = fresh_fit(model, effects, train).theta
        return self.theta[i]

    def accept(self):
        """The candidate of the last cross-validation joins every fold's model."""
        self.theta = list(self.pending)

    def drop(self, sl):
        """Remove the parameters ``sl`` (an effect taken out) from every fold."""
        self.theta = [None if t is None else np.delete(t, np.arange(sl.start, sl.stop)) for t in self.theta]


def fresh_fit(model, effects, train, max_nfev=20):
    """The model with ``effects`` fitted on the passages ``train`` alone, the
    way the loop builds it: the baseline (own scan), then each effect in turn
    from its own screen, then everything together."""
    from loadshare.loop.baseline import fit_baseline, screen_fit

    f = fit_baseline(model, train, record=False)
    th = f.theta
    for i, e in enumerate(effects):
        th = screen_fit(model, list(effects[:i]), th, e, train).theta
    if effects:
        f = fit_theta(model, list(effects), th, list(range(th.size)), train, max_nfev=max_nfev)
    return f


def cross_validate(model, cur_effects, cand, states: FoldStates, k=3, max_nfev=15):
    """Held-out MSE of the current model and of the candidate, per fold.

    Folds are over passages; in each, both models are fitted on the
    training passages from starting points found on them (the fold's own
    current model, the candidate's own screen): base and candidate
    parameters free, accepted effects held at the fold's values.  An effect
    confined to one passage (a single log file) is cross-validated over that
    passage's channels instead, because no other passage can tell its
    parameter; there the current model starts from the passage fold that
    holds that passage out (it has seen none of its channels) and is refitted
    on the training channels.  Returns (mse_current (k,), mse_candidate (k,))."""
    from loadshare.loop.baseline import screen_fit

    base_free = [0, 1, 2]
    i0 = LOOP_N_BASE + sum(e.n_params for e in cur_effects)
    cand_free = list(range(i0, i0 + cand.n_params))
    effs = list(cur_effects) + [cand]
    touched = cand.passages_touched(model) if hasattr(cand, "passages_touched") else None
    out_c, out_n = [], []
    if touched is not None and len(touched) < 2:
        # start from the passage fold that holds the touched passage out: it
        # never saw any of that passage's channels
        i_out = next((i for i, (_, te) in enumerate(states.splits) if touched and touched[0] in te), None)
        for train, test in _channel_folds(model, touched, k):
            if i_out is not None:
                th = states.current(model, cur_effects, i_out)
            else:
                th = fresh_fit(model, cur_effects, train).theta
            fc = fit_theta(model, cur_effects, th, base_free, train, max_nfev=max_nfev)
            fs = screen_fit(model, list(cur_effects), fc.theta, cand, train)
            fn = fit_theta(model, effs, fs.theta, base_free + cand_free, train, max_nfev=max_nfev)
            out_c.append(heldout_mse(model, cur_effects, fc.theta, train, test))
            out_n.append(heldout_mse(model, effs, fn.theta, train, test))
        states.pending = [None] * len(states.splits)
        return np.array(out_c), np.array(out_n)
    for i in range(len(states.splits)):
        train, test = states.passages(model, i)
        th = states.current(model, cur_effects, i)
        fc = fit_theta(model, cur_effects, th, base_free, train, max_nfev=max_nfev)
        fs = screen_fit(model, list(cur_effects), fc.theta, cand, train)
        fn = fit_theta(model, effs, fs.theta, base_free + cand_free, train, max_nfev=max_nfev)
        states.pending[i] = fn.theta
        out_c.append(heldout_mse(model, cur_effects, fc.theta, train, test))
        out_n.append(heldout_mse(model, effs, fn.theta, train, test))
    return np.array(out_c), np.array(out_n)


def cv_verdict(mse_cur, mse_new, min_gain=0.005):
    """(accepted?, mean relative gain): the rule of the module docstring."""
    gain = 1.0 - mse_new / mse_cur
    k = gain.size
    need = math.ceil(2 * k / 3)
    ok = bool((gain > 0).sum() >= need and gain.mean() > min_gain)
    return ok, float(gain.mean())
