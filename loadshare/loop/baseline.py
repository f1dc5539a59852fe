"""Fitting the loop's model: the baseline track and any set of effects.

The baseline is the linear, uniformly supported discrete beam of
:mod:`loadshare.loop.track` driven by every axle of every passage
(quasi-static superposition), with three parameters: the support stiffness
``k0`` [N/m per sleeper, rail pad and ballast in series], the rail pad
stiffness ``k_pad`` [N/m per sleeper] that sets how much of the rail's
deflection the sleeper shares (``s = w - R / k_pad``; the rails' ``EI`` is
the rail section's, fitted at the end where the data fix it:
:func:`profile_bending_stiffness`), and the uniform viscous damping of the
supports ``c0`` [N s/m per sleeper] (every ballast bed damps; to first
order it delays the quasi-static response by about ``c0 / k0``, which a
purely elastic baseline would leave in every residual).  Parameters are fitted by non-linear least
squares (trust region reflective, in units of each parameter's typical
size) on every finite sample of every displacement channel; the channel
zero levels are profiled out in closed form.

Parameter covariance: ``(J^T J)^{-1} s^2 tau``, the Gauss-Newton covariance
inflated by the residual's correlation length ``tau`` (samples), because
neighbouring residual samples are not independent.
"""
from __future__ import annotations

import numpy as np
from scipy import optimize

from loadshare.loop.model import Fit, LoopModel

BASE_LOWER = np.array([np.log(5e6), np.log(3e7), -1e6])
BASE_UPPER = np.array([np.log(3e9), np.log(3e11), 2e7])
BASE_SCALE = np.array([1.0, 1.0, 1e5])


def _bounds_and_scale(effects):
    lo, hi, sc = [BASE_LOWER], [BASE_UPPER], [BASE_SCALE]
    for e in effects:
        a, b = e.bounds()
        lo.append(a)
        hi.append(b)
        sc.append(np.asarray(e.scale, float))
    return np.concatenate(lo), np.concatenate(hi), np.concatenate(sc)


def _dot(a, b) -> float:
    """Dot product of two vectors without the threaded BLAS call (which
    thrashes on a busy machine for the vector sizes of the loop)."""
    return float(np.einsum("i,i->", a, b))


def stack(R) -> np.ndarray:
    """Finite residual values of a list of arrays, flattened."""
    v = np.concatenate([r.ravel() for r in R]) if R else np.empty(0)
    return v[np.isfinite(v)]


def fit_theta(model: LoopModel, effects, theta0, free, passages=None, max_nfev=50, want_cov=False):
    """Least-squares fit of the parameters ``free`` (indices into ``theta``).

    Returns a :class:`~loadshare.loop.model.Fit` (offsets profiled on the
    passages fitted)."""
    passages = model.data.passages if passages is None else passages
    theta0 = np.asarray(theta0, float).copy()
    free = np.asarray(free, int)
    lo, hi, sc = _bounds_and_scale(effects)
    cache = {} if not np.any(free < LoopModel.N_BASE) and not any(
        e.stage != "channel" for e, s in zip(effects, model.layout(effects))
        if np.any((free >= s.start) & (free < s.stop))) else None

    def fun(u):
        th = theta0.copy()
        th[free] = u * sc[free]
        R, _ = model.residuals(th, effects, passages, sleeper_cache=cache)
        return stack(R)

    u0 = np.clip(theta0[free], lo[free] + 1e-12, hi[free] - 1e-12) / sc[free]
    cov = None
    if free.size:
        res = optimize.least_squares(fun, u0, bounds=(lo[free] / sc[free], hi[free] / sc[free]),
                                     method="trf", max_nfev=max_nfev, x_scale=1.0, diff_step=1e-4)
        theta0[free] = res.x * sc[free]
        r = res.fun
        if want_cov:
            J = res.jac * sc[free][None, :] ** -1  # d r / d theta
            try:
                cov = np.linalg.pinv(J.T @ J) * _dot(r, r) / max(r.size - free.size, 1)
            except np.linalg.LinAlgError:
                cov = None
    else:
        r = fun(np.empty(0))
    return Fit(list(effects), theta0, _dot(r, r), int(r.size), cov, [int(i) for i in free])


def screen_fit(model, effects, theta, cand, passages, cache=None):
    """Best fit of the candidate's own parameter, everything else held.

    One-parameter effects (and effects with a ``screen_index``: that
    parameter, the others at their first start) are fitted by secant
    Gauss-Newton steps from each starting point (four model evaluations
    per start, within the bounds); the residual is
    ``r(q) ~ r(q_a) + J (q - q_a)`` with ``J`` the secant of the last two
    points.  Effects with more parameters use the full fit.
    """
    effs = effects + [cand]
    i0 = theta.size
    # (a stiffness profile has a ``basis`` too, over the sleepers, not a channel's time)
    if getattr(cand, "closed_form_screen", False):
        return _screen_linear(model, effects, theta, cand, passages, cache)
    si = getattr(cand, "screen_index", None)
    if cand.n_params != 1 and si is None:
        best = None
        for start in cand.starts:
            th = np.concatenate([theta, np.asarray(start, float)])
            f = fit_theta(model, effs, th, list(range(i0, i0 + cand.n_params)), passages, max_nfev=12)
            if best is None or f.rss < best.rss:
                best = f
        return best
    si = 0 if si is None else int(si)
    lo, hi = cand.bounds()
    lo, hi, sc = float(lo[si]), float(hi[si]), float(cand.scale[si])
    use_cache = cache if cand.stage == "channel" else None
    q_rest = np.asarray(cand.starts[0], float).copy()

    def res(q):
        qq = q_rest.copy()
        qq[si] = q
        R, _ = model.residuals(np.concatenate([theta, qq]), effs, passages, sleeper_cache=use_cache)
        return stack(R)

    q0 = float(cand.null[si])
    r0 = res(q0)
    best_q, best_r = q0, r0
    for start in cand.starts:
        qa, ra = q0, r0
        qb = float(np.clip(start[si] if start[si] != q0 else q0 + sc, lo, hi))
        rb = res(qb)
        for _ in range(3):
            if qb == qa:
                break
            J = (rb - ra) / (qb - qa)
            jj = _dot(J, J)
            if jj <= 0:
                break
            qn = float(np.clip(qb - _dot(rb, J) / jj, lo, hi))
            if abs(qn - qb) < 1e-3 * sc:
                break
            qa, ra = qb, rb
            qb, rb = qn, res(qn)
        for q, r in ((qa, ra), (qb, rb)):
            if _dot(r, r) < _dot(best_r, best_r):
                best_q, best_r = q, r
    qq = q_rest.copy()
    qq[si] = best_q
    return Fit(effs, np.concatenate([theta, qq]), _dot(best_r, best_r), int(best_r.size))


def _load_state(passages) -> np.ndarray:
    """The passages' axle loads (logarithms) and wheel splits, as one vector."""
    return np.concatenate([np.log(p.load_N) for p in passages]
                          + [p.wheel_split if p.wheel_split is not None else np.zeros(p.load_N.size)
                             for p in passages])


def _set_load_state(model, passages, v) -> None:
    n = sum(p.load_N.size for p in passages)
    i = 0
    for p in passages:
        m = p.load_N.size
        p.load_N = np.exp(v[i:i + m])
        if p.wheel_split is not None:
            p.wheel_split = np.clip(v[n + i:n + i + m], -0.5, 0.5)
        i += m
        model.forget(p)


def alternate_with_loads(model: LoopModel, effects, fit: Fit, free, *, rounds, iterations, max_nfev,
                         tol=2e-3, accelerate=True, depth=3) -> Fit:
    """Refine the axle loads on ``fit`` (:func:`refine_loads`) and refit its
    ``free`` parameters, in turn, until a refinement changes no load by
    ``tol`` (at most ``rounds`` rounds).

    The loads and a support law that grows with the load (a stiffening
    ballast, a void that closes) trade off: a heavier axle and a softer law
    explain a deep influence line alike.  Taking one, then the other, then
    zig-zags along that valley and converges geometrically, as slowly as the
    two are correlated (on a stiffening sandy bed the exponent still moved
    by 0.05 a round after ten rounds).  So every round after the first is
    extrapolated along the last rounds' steps, Anderson's mixing of depth ``depth`` on
    the joint state ``x`` (the free parameters in their scale units, the
    logarithms of the loads, the wheel splits): with the round ``G``, its
    step ``f_i = G(x_i) - x_i`` and the differences ``dG``, ``dF`` of the
    last ``depth + 1`` rounds' ``G`` and ``f``,

        x_{i+1} = G(x_i) - dG gamma,   gamma = argmin |f_i - dF gamma|,

    kept only where it lowers the residual below the round's own (a
    safeguard: an extrapolation never makes the fit worse).  The returned
    fit is always a round's own least-squares fit.  ``accelerate=False``
    alternates plainly.
    """
    P = model.data.passages
    free = np.asarray(free, int)
    lo, hi, sc = _bounds_and_scale(effects)
    hist: list = []
    for r in range(rounds):
        x0 = np.concatenate([fit.theta[free] / sc[free], _load_state(P)])
        change = refine_loads(model, fit.theta, effects, iterations=iterations)
        fit = fit_theta(model, effects, fit.theta, free, P, max_nfev=max_nfev, want_cov=True)
        if change < tol or r == rounds - 1:
            break
        g = np.concatenate([fit.theta[free] / sc[free], _load_state(P)])
        hist = (hist + [(g, g - x0)])[-(depth + 1):]
        if not accelerate or len(hist) < 2:
            continue
        dG = np.stack([hist[i + 1][0] - hist[i][0] for i in range(len(hist) - 1)], 1)
        dF = np.stack([hist[i + 1][1] - hist[i][1] for i in range(len(hist) - 1)], 1)
        gamma, *_ = np.linalg.lstsq(dF, hist[-1][1], rcond=None)
        x = g - dG @ gamma
        th = fit.theta.copy()
        th[free] = np.clip(x[:free.size] * sc[free], lo[free] + 1e-12, hi[free] - 1e-12)
        _set_load_state(model, P, x[free.size:])
        v = stack(model.residuals(th, effects, P)[0])
        if _dot(v, v) < fit.rss:
            fit = Fit(fit.effects, th, _dot(v, v), int(v.size), fit.cov, fit.free)
        else:
            _set_load_state(model, P, g[free.size:])
    return fit


def _screen_linear(model, effects, theta, cand, passages, cache=None) -> Fit:
    """Screen of an effect that adds ``basis @ p`` to its one channel: the
    least-squares ``p`` on the current residual of that channel, less the
    basis' mean (the channel's zero level is profiled anyway), in closed
    form; the returned fit is the residual at that ``p`` (with its timing)."""
    # a channel's effect: the sleepers' response is shared with the other screens
    R, _ = model.residuals(theta, effects, passages, sleeper_cache=cache)
    c = model.channel_index(cand.channel)
    rows, cols = [], []
    for p, r in zip(passages, R):
        ok = np.isfinite(r[:, c])
        rows.append(r[ok, c])
        cols.append(cand.basis(model, p)[ok])
    y, B = np.concatenate(rows), np.concatenate(cols)
    lo, hi = cand.bounds()
    q = np.zeros(cand.n_params)
    if y.size > cand.n_params:
        B = B - B.mean(0)
        q, *_ = np.linalg.lstsq(B, y - y.mean(), rcond=None)
        q = np.clip(q, lo, hi)
    th = np.concatenate([theta, q])
    v = stack(model.residuals(th, effects + [cand], passages, sleeper_cache=cache)[0])
    return Fit(effects + [cand], th, _dot(v, v), int(v.size))


def fit_baseline(model: LoopModel, passages=None, record=True) -> Fit:
    """The linear, uniform-support baseline: ``k0``, then ``(k0, k_pad, c0)``.

    ``k0`` is found first on a coarse logarithmic scan (the residual is far
    from quadratic when the stiffness is off by a factor of ten), then both
    parameters are refined together.
    """
    passages = model.data.passages if passages is None else passages
    best = None
    for k in np.exp(np.linspace(np.log(1e7), np.log(1e9), 9)):
        th = np.array([np.log(k), np.log(1e11), 0.0])
        R, _ = model.residuals(th, [], passages)
        v = stack(R)
        rss = _dot(v, v)
        if best is None or rss < best[0]:
            best = (rss, th)
    fit = fit_theta(model, [], best[1], [0], passages, max_nfev=30)
    fit = fit_theta(model, [], fit.theta, [0, 2], passages, max_nfev=30)
    # the pad shares the deflection with the ballast: start it from the stiff end
    best = None
    for kp in (3e9, 1e9, 4e8):
        th = fit.theta.copy()
        th[1] = np.log(kp)
        f = fit_theta(model, [], th, [0, 1, 2], passages, max_nfev=60, want_cov=True)
        if best is None or f.rss < best.rss:
            best = f
    fit = best
    if record:
        model._fitted_k0 = float(np.exp(fit.theta[0]))
        model._fitted_kpad = float(np.exp(fit.theta[1]))
    return fit


def refine_loads(model: LoopModel, theta, effects, passages=None, iterations=2, wheels=True) -> float:
    """Re-estimate every axle load of every passage with the current model,
    and with ``wheels`` how each axle shares it between its two wheels.

    Axle loads from the logs (:mod:`loadshare.passages.finder`) are amplitudes scaled
    to the locomotive's nominal load, uncertain by a few per cent per axle,
    which would leave a few per cent of every influence line in the
    residual.  The sleeper response is linear in each axle's load, so with
    the contribution ``Y_j`` of axle ``j`` (its load times its influence
    lines, through the pad) the correction is the linear least-squares
    solution of ``r = sum_j b_j Y_j``, ``Q_j <- Q_j (1 + b_j)``; the
    non-linear support laws and channel effects enter through the residual
    only (one step is first order; it is iterated).  Load and support
    stiffness share one scale, so the leading vehicles' mean load over the
    campaign is kept as it was (the locomotives' nominal load).

    The two wheels of an axle do not carry the same load: the vehicle's
    payload sits off its centre line, it rolls on its springs, and each
    wheel has its own out-of-roundness (the wheel-borne part of the dynamic
    load).  So a wheel pair carries ``Q_L,R = Q_j (1 +- e_j) / 2``.  The
    antisymmetric part ``e_j Q_j`` rolls the sleepers under the axle (the rail
    pair of :class:`~loadshare.loop.effects.LateralImbalance`): left and right
    transducers see it with opposite signs, the centre ones not at all.
    ``e_j`` is solved in the same least squares from the roll contribution
    ``U_j`` of axle ``j`` (``r = sum_j b_j Y_j + e_j U_j``).  What all axles of
    the campaign share, the load-weighted mean of ``e``, is left out: it is
    the track-wide ``lateral_imbalance`` that the loop tests as an effect.
    Updates the passages in place; returns the largest relative change of a
    load.
    """
    passages = model.data.passages if passages is None else passages
    worst = 0.0
    for _ in range(iterations):
        influence = model.axle_influence(theta, effects, wheels)
        R, _ = model.residuals(theta, effects, passages)
        lead_before = float(np.mean(np.concatenate([p.load_N[p.axle_vehicle == p.axle_vehicle[0]]
                                                    for p in passages])))
        for p, r in zip(passages, R):
            cols, roll = model.axle_columns(influence, p)
            use = [j for j, c in enumerate(cols) if c is not None]
            if not use:
                continue
            ok = np.isfinite(r)
            X = np.stack([cols[j][ok] for j in use] + ([roll[j][ok] for j in use] if wheels else []), axis=1)
            sol, *_ = np.linalg.lstsq(X, r[ok], rcond=None)
            b = np.clip(sol[:len(use)], -0.5, 0.5)
            if wheels:
                if p.wheel_split is None:
                    p.wheel_split = np.zeros(p.load_N.size)
                p.wheel_split[use] = np.clip(p.wheel_split[use] + sol[len(use):], -0.5, 0.5)
            p.load_N[use] = p.load_N[use] * (1.0 + b)
            worst = max(worst, float(np.max(np.abs(b))))
            model.forget(p)
        # the overall scale belongs to the stiffness: keep the leading
        # vehicles' mean load over the campaign (the nominal anchor of the
        # load estimates).  Over the campaign, not per passage: a train's
        # locomotive does not weigh its nominal load to the per cent on
        # every passage, and holding each one there left the passages'
        # own scale in the residual
        lead_after = np.concatenate([p.load_N[p.axle_vehicle == p.axle_vehicle[0]] for p in passages])
        if lead_after.size and np.mean(lead_after) > 0:
            scale = lead_before / float(np.mean(lead_after))
            for p in passages:
                p.load_N *= scale
                model.forget(p)
        if wheels:
            # the campaign's common split belongs to the lateral_imbalance effect
            q = np.concatenate([p.load_N for p in passages if p.wheel_split is not None] or [np.zeros(0)])
            e = np.concatenate([p.wheel_split for p in passages if p.wheel_split is not None] or [np.zeros(0)])
            if q.size and np.sum(q) > 0:
                mean = float(np.sum(q * e) / np.sum(q))
                for p in passages:
                    if p.wheel_split is not None:
                        p.wheel_split = p.wheel_split - mean
                        model.forget(p)
    return worst


def profile_bending_stiffness(model: LoopModel, effects, fit: Fit, *, loads_known: bool, tau: float = 1.0,
                              step=0.04, span=0.3, tol=0.003, max_nfev=15, bic_threshold=10.0,
                              max_halfwidth=0.02, min_change=0.01) -> tuple[Fit, dict]:
    """The rails' bending stiffness as the track shows it, ``EI = f EI_nominal``.

    The section's ``EI`` is a handbook value (``E`` taken as 206 or 210 GPa,
    the rail worn or new, the fastenings' rotational restraint left out);
    the influence lines' width depends on it and on the supports, and a few
    per cent off leave a shape error at every sleeper near every axle that
    no support effect and no load can take (the pad's share then bends to
    compensate, wrongly).  ``u = log f`` is profiled: at each ``u`` every
    parameter of ``fit`` is refitted (loads held), and the RSS ``g(u)`` is
    minimised by successive parabolas through the three best points, from
    ``u = 0, +-step``, within ``|u| <= span``, until the vertex moves less
    than ``tol``.  The loads are then refined at the chosen ``f`` (when they
    were estimated from the logs).  The 95 % interval of ``f`` comes from the
    parabola's curvature ``a`` as the Gauss-Newton one:
    ``sd(u) = sqrt(2 s^2 tau / a)``, ``s^2 = RSS / n``, inflated by the
    residual's correlation length ``tau`` [samples].  ``f`` is taken only
    where the data fix it: the change of the information criterion,
    ``(n / tau) ln(RSS_f / RSS_1) + ln(n / tau)``, below ``-bic_threshold``
    and the 95 % interval of ``u`` within ``+-max_halfwidth`` (on a uniform
    support ``EI`` and the pad trade off and the profile is flat), and the
    change at least ``min_change``: the interval is that of the model's fit,
    narrower than the model's own errors make it (on the generator's
    campaign with a void, whose rails are the section's, the profile takes
    1.0048, 1.0045-1.0051), and a change under 1 % is inside what handbooks
    differ by (E = 206 or 210 GPa); else the section's ``EI`` stays.  The
    loop profiles only where an accepted effect varies the support's
    stiffness along the track: under a uniform or a load-dependent support
    the profile took the model's error for the rail (0.910 under the
    generator's stiffening exponent of 3, 0.981 under its lateral
    imbalance, on rails that are the section's).  Returns the fit at the
    chosen ``f`` (the model is left set to it) and a record of the search.
    """
    P = model.data.passages
    free = list(range(fit.theta.size))
    f0 = model.ei_factor
    pts = {0.0: fit}

    def at(u):
        model.set_bending_stiffness(f0 * np.exp(u))
        near = min(pts, key=lambda v: abs(v - u))
        return fit_theta(model, effects, pts[near].theta, free, P, max_nfev=max_nfev)

    def parabola():
        # the RSS's parabola through the three best points: (curvature, slope) coefficients
        u3 = sorted(sorted(pts, key=lambda v: pts[v].rss)[:3])
        return np.polyfit(u3, [pts[v].rss for v in u3], 2)[:2]

    for u in (-step, step):
        pts[u] = at(u)
    for _ in range(6):
        a, b = parabola()
        if a > 0:
            new = float(np.clip(-b / (2 * a), -span, span))
        else:
            # no minimum between the points: step on past the best one
            ub = min(pts, key=lambda v: pts[v].rss)
            new = float(np.clip(ub + (1.0 if ub >= 0 else -1.0) * 2 * step, -span, span))
        if min(abs(new - v) for v in pts) < tol:
            break
        pts[new] = at(new)
    u_best = min(pts, key=lambda v: pts[v].rss)
    a = parabola()[0]
    tau = max(float(tau), 1.0)
    sd = float(np.sqrt(2.0 * (pts[u_best].rss / max(pts[u_best].n, 1)) * tau / a)) if a > 0 else float("inf")
    interval = [float(f0 * np.exp(u_best - 1.96 * sd)), float(f0 * np.exp(u_best + 1.96 * sd))] if sd < 1.0 else None
    n_eff = fit.n / tau
    d_bic = float(n_eff * np.log(pts[u_best].rss / fit.rss) + np.log(n_eff)) if u_best != 0.0 else 0.0
    tried = [{"factor": float(f0 * np.exp(u)), "rmse_mm": float(pts[u].rmse * 1e3)} for u in sorted(pts)]
    # on a uniform support the width of the influence lines is EI / k with
    # the pad's share of the deflection: EI and the pad trade off and the
    # profile is flat; EI is taken from the data only where they fix it
    if not (d_bic < -bic_threshold and 1.96 * sd < max_halfwidth and abs(u_best) >= min_change):
        model.set_bending_stiffness(f0)
        # the profile's own best and interval are kept for the record
        why = ("the information criterion does not favour it" if not d_bic < -bic_threshold else
               "the profile is too flat to fix it" if not 1.96 * sd < max_halfwidth else
               "the change is under what handbooks differ by")
        return fit, {"factor": float(f0), "fitted": False, "delta_bic": d_bic, "reason": why,
                     "best_factor": float(f0 * np.exp(u_best)), "factor_interval_95": interval, "tried": tried}
    model.set_bending_stiffness(f0 * np.exp(u_best))
    best = pts[u_best]
    if not loads_known:
        best = alternate_with_loads(model, effects, best, free, rounds=3, iterations=1, max_nfev=20)
    else:
        best = fit_theta(model, effects, best.theta, free, P, max_nfev=20, want_cov=True)
    record = {"factor": float(model.ei_factor), "fitted": True, "delta_bic": d_bic,
              "factor_interval_95": interval, "tried": tried}
    return best, record
