"""Sleeper load-sharing ratios: the mathematics of the paper's Section 3.

Pure functions on arrays whose *last* axis runs over sleepers, each array
accompanied by its sleeper labels written as the paper writes them
(``"3'"``, ``"2'"``, ``"1"``, ``"2"``, ...).  Leading axes (passages,
bootstrap replicates) are carried through untouched, so the same call serves
one passage or a whole campaign.

Equations
---------
Eq. (2), the measured sharing ratio of sleeper *i*::

    beta_i = D_i / sum_j w_j D_j            (x total, in %)

``D_i`` is the sleeper displacement under the load peak (m; any unit, the
ratio is dimensionless), ``w_j`` the weight of each sleeper (1 in the paper).
A single axle normalises to ``total = 100 %``; the paper's dual-axle ratios
(two wheels on one rail) add up to 200 %, i.e. 100 % per axle.

Mirroring (linear elastic, symmetric track):

* single axle: the axle above Sleeper 1, Sleepers 2, 3 mirrored about
  Sleeper 1 give 2', 3' on the unmeasured side;
* dual axle (a bogie, Wheel A above Sleeper 1, Wheel B above Sleeper 4):
  two instants are combined, and Sleepers 5, 6, 7 behind Wheel B are
  mirrored about the bogie centre to 5', 6', 7' in front of Wheel A.

Main-sleeper reduction: sleepers whose share is below a threshold (5 %) are
dropped and the others are renormalised to the total; the paper then prints
the rounded percentages and a ratio string (Section 3.1: 26/48/26 %,
"1.3:2.4:1.3"; Section 3.2: 26/47/25/27/49/26 %, "2.6:4.7:2.5:4.9:2.6").

Bootstrap intervals resample whole passages (the independent unit of a
campaign), with percentile intervals; a clean-vs-sandy "Difference" row
(sandy minus clean, as in Tables 1 and 2) takes its interval from the
replicate-wise difference of the two independent bootstraps.
"""
from __future__ import annotations

from dataclasses import dataclass
from decimal import ROUND_HALF_UP, Decimal
from typing import Any, Callable, Sequence

import numpy as np

from loadshare.errors import InputError

__all__ = [
    "RatioInputError",
    "sharing_ratios",
    "sleeper_positions",
    "select_sleepers",
    "mirror_single_axle",
    "combine_dual_axle",
    "ReducedRatios",
    "reduce_main_sleepers",
    "round_half_up",
    "ratio_string",
    "PAPER_RATIO_DIVISOR",
    "BootstrapResult",
    "bootstrap_ci",
    "difference_row",
]


class RatioInputError(InputError, ValueError):
    """Bad input to the ratio mathematics or to a track model.

    Both an :class:`~loadshare.errors.InputError` (so the command line shows
    it on one line) and a :class:`ValueError` (so numerical callers can catch
    it the usual way)."""


# ---------------------------------------------------------------- helpers


def _labels(labels: Sequence[Any], n: int | None = None, what: str = "labels") -> list[str]:
    out = [str(s).strip() for s in labels]
    if n is not None and len(out) != n:
        raise RatioInputError(f"{len(out)} {what} for {n} sleepers: the last axis of the values "
                              "must have one entry per label")
    if len(set(out)) != len(out):
        raise RatioInputError(f"duplicate sleeper label in {out}")
    return out


def _index(labels: list[str], wanted: Sequence[Any]) -> list[int]:
    idx = []
    for w in wanted:
        w = str(w).strip()
        if w not in labels:
            raise RatioInputError(f"sleeper {w!r} is not among the labels {labels}")
        idx.append(labels.index(w))
    return idx


def _values(values, labels) -> tuple[np.ndarray, list[str]]:
    v = np.asarray(values, dtype=float)
    if v.ndim == 0:
        raise RatioInputError("sleeper values must be an array with one entry per sleeper")
    return v, _labels(labels, v.shape[-1])


# ---------------------------------------------------------------- Eq. (2)


def sharing_ratios(D, weights=None, total: float = 100.0) -> np.ndarray:
    """Eq. (2): beta_i = total * D_i / sum_j w_j D_j.

    Parameters
    ----------
    D : array_like (..., n)
        Sleeper displacements under the load peak (any length unit; the
        ratio is dimensionless).  The last axis runs over the sleepers of
        the influence range.
    weights : array_like (n,), optional
        ``w_i`` of Eq. (2); 1 for every sleeper when omitted (as the paper).
    total : float
        What the ratios add up to: 100 (%) for a single axle, 200 for the
        paper's dual axle (two wheels).

    Returns
    -------
    ndarray (..., n), in units of ``total`` (percent by default).
    """
    D = np.asarray(D, dtype=float)
    if D.ndim == 0 or D.shape[-1] == 0:
        raise RatioInputError("sharing_ratios needs at least one sleeper displacement")
    w = np.ones(D.shape[-1]) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (D.shape[-1],):
        raise RatioInputError(f"{w.size} weights for {D.shape[-1]} sleepers")
    if np.any(w < 0):
        raise RatioInputError("sleeper weights must not be negative")
    den = np.sum(D * w, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        beta = np.where(den != 0, D / np.where(den == 0, 1.0, den), np.nan)
    return total * beta


# ---------------------------------------------------------------- labels


def sleeper_positions(labels: Sequence[Any], spacing_m: float, mirror_centre_m: float = 0.0) -> np.ndarray:
    """Positions (m) of labelled sleepers in the project's numbering.

    Sleeper ``k`` lies at ``x = -(k-1) * spacing`` (Sleeper 1 at 0, labels
    increasing against the direction of travel).  A primed sleeper ``k'`` is
    the mirror image of ``k`` about ``mirror_centre_m``:
    ``x = 2 c - x_k``.  Single axle: ``c = 0`` (Sleeper 1), so 2' is at
    ``+spacing``.  Dual axle with the wheels above Sleepers 1 and 4:
    ``c = -1.5 spacing`` (the bogie centre), so 5' is at ``+spacing``.
    """
    if not spacing_m > 0:
        raise RatioInputError(f"sleeper spacing must be positive, got {spacing_m!r}")
    out = []
    for s in _labels(labels):
        base, prime = (s[:-1], True) if s.endswith("'") else (s, False)
        try:
            k = int(base)
        except ValueError:
            raise RatioInputError(f"sleeper label {s!r} is not a number optionally followed by '") from None
        x = -(k - 1) * spacing_m
        out.append(2.0 * mirror_centre_m - x if prime else x)
    return np.asarray(out)


def select_sleepers(labels: Sequence[Any], values, wanted: Sequence[Any]) -> tuple[list[str], np.ndarray]:
    """The sleepers ``wanted`` (in that order) out of labelled ``values`` (..., n)."""
    v, lab = _values(values, labels)
    idx = _index(lab, wanted)
    return [lab[i] for i in idx], v[..., idx]


def mirror_single_axle(labels: Sequence[Any], values, centre: str = "1",
                       mirrored: Sequence[str] = ("2", "3")) -> tuple[list[str], np.ndarray]:
    """The paper's single-axle mirroring (Section 3.1).

    With the axle above Sleeper ``centre``, Sleepers ``mirrored`` (behind
    it) are reflected about it.  Returns labels ``["3'", "2'", "1", "2",
    "3"]`` (outermost mirrored first, as Table 1) and the values (..., 5).
    """
    v, lab = _values(values, labels)
    mirrored = [str(m) for m in mirrored]
    order = [f"{m}'" for m in reversed(mirrored)] + [str(centre)] + mirrored
    src = _index(lab, list(reversed(mirrored)) + [centre] + mirrored)
    return order, v[..., src]


def combine_dual_axle(labels: Sequence[Any], at_wheel_a, at_wheel_b,
                      from_a: Sequence[str] = (),
                      from_b: Sequence[str] = ("1", "2", "3", "4", "5", "6", "7"),
                      mirrored: Sequence[str] = ("5", "6", "7")) -> tuple[list[str], np.ndarray]:
    """The paper's two-step dual-axle combination (Section 3.2).

    Parameters
    ----------
    labels : the sleeper labels of the two displacement arrays.
    at_wheel_a : array_like (..., n)
        Displacements when Wheel A (front wheel of the bogie) is directly
        above Sleeper 1 (the paper's second step).
    at_wheel_b : array_like (..., n)
        Displacements when Wheel B (rear wheel) is directly above Sleeper 4
        (the paper's first step).
    from_a, from_b : which of the measured sleepers each instant supplies.
        The paper's text reads: the first step (Wheel B above Sleeper 4)
        gives Sleepers 1 ... 7 and the second only the mirrored ones, which
        is the default; ``from_a=("1", "2")`` with the rest from B instead
        takes each sleeper when its nearer wheel is exactly above a sleeper
        (the 30 mm mismatch of a 1.83 m bogie on 0.6 m spacing moves to the
        other wheel).
    mirrored : sleepers of the *Wheel A* instant that are reflected about
        the bogie centre to ``5'``, ``6'``, ``7'`` in front of Wheel A (the
        paper: "the displacements of Sleeper 5, 6 and 7 in the second step
        ... marked as Sleeper 5', 6' and 7'").

    Returns
    -------
    labels ``["7'", "6'", "5'", "1", ..., "7"]`` and values (..., n).  Table 2
    keeps ``6' 5' 1 2 3 4 5 6`` (use :func:`select_sleepers`).
    """
    a, lab = _values(at_wheel_a, labels)
    b = np.asarray(at_wheel_b, dtype=float)
    if b.shape != a.shape:
        raise RatioInputError(f"the two dual-axle instants have different shapes {a.shape} and {b.shape}")
    overlap = set(map(str, from_a)) & set(map(str, from_b))
    if overlap:
        raise RatioInputError(f"sleepers {sorted(overlap)} are taken from both instants")
    own = [s for s in lab if s in set(map(str, from_a)) | set(map(str, from_b))]
    own.sort(key=lambda s: int(s))
    out_lab = [f"{m}'" for m in reversed(list(map(str, mirrored)))] + own
    cols = [a[..., _index(lab, [m])[0]] for m in reversed(list(map(str, mirrored)))]
    for s in own:
        src = a if s in set(map(str, from_a)) else b
        cols.append(src[..., _index(lab, [s])[0]])
    return out_lab, np.stack(cols, axis=-1)


# ---------------------------------------------------------------- reduction


def round_half_up(x, decimals: int = 0) -> np.ndarray:
    """Round as the paper (and a hand calculation) does: halves away from zero.

    NumPy rounds halves to even (``round(0.5) == 0``), which would change
    printed ratios such as 2.45 -> 2.4; here it is 2.5."""
    arr = np.asarray(x, dtype=float)
    q = Decimal(1).scaleb(-decimals)
    flat = [float(Decimal(repr(float(v))).quantize(q, rounding=ROUND_HALF_UP)) if np.isfinite(v) else v
            for v in arr.ravel()]
    return np.asarray(flat, dtype=float).reshape(arr.shape)


#: What the paper divides its rounded percentages by for the ratio string:
#: 20 for the single axle (26/48/26 % -> 1.3:2.4:1.3) and 10 for the dual
#: axle (26/47/25/27/49/26 % -> 2.6:4.7:2.5:2.7:4.9:2.6).  The paper gives no
#: rule; these are the two divisors that reproduce both printed strings.
PAPER_RATIO_DIVISOR = {"single": 20.0, "dual": 10.0}


def ratio_string(percent, divisor: float = 20.0, decimals: int = 1, sep: str = ":") -> str:
    """The paper's ratio string: rounded percentages / divisor, one decimal.

    ``ratio_string([26, 48, 26], 20) == "1.3:2.4:1.3"``.  Every sleeper is
    written; note that the paper's dual-axle string "2.6:4.7:2.5:4.9:2.6"
    omits the fourth term (Sleeper 3, 2.7) of the six percentages it lists,
    which this function does not reproduce (``"2.6:4.7:2.5:2.7:4.9:2.6"``).
    """
    if not divisor > 0:
        raise RatioInputError(f"ratio divisor must be positive, got {divisor!r}")
    vals = round_half_up(np.asarray(percent, dtype=float) / divisor, decimals)
    if vals.ndim != 1:
        raise RatioInputError("ratio_string takes one row of percentages")
    return sep.join(f"{v:.{decimals}f}" for v in vals)


@dataclass(frozen=True)
class ReducedRatios:
    """Result of :func:`reduce_main_sleepers`.

    Attributes
    ----------
    labels : the main sleepers kept.
    percent : their renormalised shares (..., n_kept), unrounded.
    rounded : ``percent`` rounded half-up to integers (what the paper prints).
    dropped : the labels dropped (share below the threshold).
    string : the ratio string of the rounded shares (one row only, else "").
    """

    labels: list[str]
    percent: np.ndarray
    rounded: np.ndarray
    dropped: list[str]
    string: str


def reduce_main_sleepers(labels: Sequence[Any], ratios, threshold: float = 5.0,
                         total: float | None = None, divisor: float | None = None,
                         decimals: int = 1) -> ReducedRatios:
    """Drop sleepers whose share is below ``threshold`` and renormalise.

    Parameters
    ----------
    labels : sleeper labels of ``ratios``.
    ratios : array_like (n,) or (..., n)
        Sharing ratios in percent (Eq. 2).  With leading axes, a sleeper is
        dropped when its *mean* share is below the threshold, so that every
        row keeps the same sleepers.
    threshold : float
        Share (%) below which a sleeper is not a main sleeper (5 % in the
        paper).
    total : float, optional
        What the kept shares are renormalised to; by default what the input
        adds up to, rounded to a multiple of 100 (100 single, 200 dual).
    divisor : float, optional
        For the ratio string; default ``total / 5`` for a 100 % total and
        ``total / 20`` for 200 % (:data:`PAPER_RATIO_DIVISOR`).
    """
    r, lab = _values(ratios, labels)
    mean = r.reshape(-1, r.shape[-1]).mean(axis=0)
    sums = r.sum(axis=-1)
    if total is None:
        total = float(np.round(np.nanmean(sums) / 100.0) * 100.0) or float(np.nanmean(sums))
    keep = mean >= threshold
    if not np.any(keep):
        raise RatioInputError(f"no sleeper has a share of at least {threshold} %")
    kept = r[..., keep]
    percent = total * kept / kept.sum(axis=-1, keepdims=True)
    rounded = round_half_up(percent, 0)
    if divisor is None:
        # the paper's two divisors, 20 for 100 % and 10 for 200 %
        divisor = total / 20.0 if total >= 150.0 else total / 5.0
    s = ratio_string(rounded, divisor, decimals) if rounded.ndim == 1 else ""
    return ReducedRatios(labels=[l for l, k in zip(lab, keep) if k], percent=percent,
                         rounded=rounded, dropped=[l for l, k in zip(lab, keep) if not k], string=s)


# ---------------------------------------------------------------- bootstrap


@dataclass(frozen=True)
class BootstrapResult:
    """A statistic with a percentile bootstrap interval.

    Attributes
    ----------
    estimate : the statistic on the original sample.
    low, high : the interval bounds (percentiles ``(100-ci)/2`` and
        ``(100+ci)/2`` of the replicates).
    ci : coverage in percent.
    replicates : (n_boot, ...) the bootstrap replicates (kept so that
        derived quantities, e.g. :func:`difference_row`, can be propagated).
    """

    estimate: np.ndarray
    low: np.ndarray
    high: np.ndarray
    ci: float
    replicates: np.ndarray

    @property
    def stderr(self) -> np.ndarray:
        """Standard deviation of the replicates (bootstrap standard error)."""
        return np.nanstd(self.replicates, axis=0, ddof=1)


def _take(samples, idx):
    if isinstance(samples, np.ndarray):
        return samples[idx]
    return [samples[i] for i in idx]


def bootstrap_ci(samples_by_passage, statistic: Callable[[Any], Any], n_boot: int = 2000,
                 ci: float = 95.0, seed: int | None = 0) -> BootstrapResult:
    """Percentile bootstrap over passages.

    Parameters
    ----------
    samples_by_passage : array_like (n_passages, ...) or a sequence
        One entry per passage (an array row, or any object: a tuple of model
        inputs and outputs, ...).  Passages are resampled with replacement;
        what lies inside one passage stays together.
    statistic : callable
        ``statistic(resampled) -> float or array``; receives an array when an
        array was given, otherwise a list.
    n_boot : int
        Number of replicates.
    ci : float
        Interval coverage, percent (0 < ci < 100).
    seed : int or None
        Seed of ``numpy.random.default_rng``: the same seed gives the same
        interval.
    """
    if isinstance(samples_by_passage, np.ndarray) or not isinstance(samples_by_passage, (list, tuple)):
        samples = np.asarray(samples_by_passage)
        if samples.ndim == 0:
            raise RatioInputError("bootstrap needs one sample per passage, got a scalar")
    else:
        samples = list(samples_by_passage)
    n = len(samples)
    if n < 2:
        raise RatioInputError(f"bootstrap needs at least 2 passages, got {n}")
    if not (0.0 < ci < 100.0):
        raise RatioInputError(f"confidence level must be between 0 and 100 %, got {ci!r}")
    if int(n_boot) < 1:
        raise RatioInputError(f"n_boot must be at least 1, got {n_boot!r}")
    rng = np.random.default_rng(seed)
    est = np.asarray(statistic(samples), dtype=float)
    reps = np.empty((int(n_boot),) + est.shape)
    for b in range(int(n_boot)):
        reps[b] = statistic(_take(samples, rng.integers(0, n, size=n)))
    lo, hi = np.nanpercentile(reps, [(100.0 - ci) / 2.0, (100.0 + ci) / 2.0], axis=0)
    return BootstrapResult(estimate=est, low=lo, high=hi, ci=float(ci), replicates=reps)


def difference_row(clean: BootstrapResult, sandy: BootstrapResult) -> BootstrapResult:
    """The Tables 1/2 "Difference" row, sandy minus clean, with an interval.

    The two sections are measured on different passages, so their bootstraps
    are independent; replicate ``b`` of the difference is
    ``sandy.replicates[b] - clean.replicates[b]`` (pairing independent draws
    is itself a draw of the difference's sampling distribution).  Both must
    have the same number of replicates, shape and coverage.
    """
    if clean.replicates.shape != sandy.replicates.shape:
        raise RatioInputError("clean and sandy bootstraps differ in shape: "
                              f"{clean.replicates.shape} and {sandy.replicates.shape}")
    if clean.ci != sandy.ci:
        raise RatioInputError(f"clean and sandy intervals have different coverage ({clean.ci} and {sandy.ci} %)")
    reps = sandy.replicates - clean.replicates
    lo, hi = np.nanpercentile(reps, [(100.0 - clean.ci) / 2.0, (100.0 + clean.ci) / 2.0], axis=0)
    return BootstrapResult(estimate=sandy.estimate - clean.estimate, low=lo, high=hi,
                           ci=clean.ci, replicates=reps)
