"""Interleaved timing of two codes on a machine whose speed drifts.

This machine's speed drifts by up to 60 % within minutes, so one run of A
then one of B compares two moments, not two codes.  The runs alternate
A, B, A, B, ...; each pair is close in time, and the figure is the median
of the per-pair ratios A/B with their range (the range says how much the
drift still shows through).
"""
from __future__ import annotations

import statistics
from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Interleaved:
    """Per-pair values of A and B (in the unit the runs return) and their ratios."""

    a: list
    b: list

    @property
    def ratios(self) -> list:
        return [x / y for x, y in zip(self.a, self.b)]

    @property
    def median_a(self) -> float:
        return statistics.median(self.a)

    @property
    def median_b(self) -> float:
        return statistics.median(self.b)

    @property
    def ratio(self) -> float:
        """Median of the per-pair ratios A/B."""
        return statistics.median(self.ratios)

    @property
    def ratio_range(self) -> tuple[float, float]:
        r = self.ratios
        return min(r), max(r)


def interleave(run_a: Callable[[], float], run_b: Callable[[], float], pairs: int,
               report: Callable[[int, float, float], None] | None = None) -> Interleaved:
    """Call ``run_a()`` and ``run_b()`` alternately ``pairs`` times; each
    returns one figure (a time or a rate).  ``report(k, a, b)`` is called
    after pair ``k`` (from 1)."""
    if pairs < 1:
        raise ValueError("pairs must be at least 1")
    a, b = [], []
    for k in range(pairs):
        a.append(run_a())
        b.append(run_b())
        if report:
            report(k + 1, a[-1], b[-1])
    return Interleaved(a, b)
