"""Ballast gradings: sieve curves of standard railway ballast, and stone sizes drawn from them.

A grading is a sieve curve: the mass percentage ``P(d)`` passing square
sieves of aperture ``d`` (m).  Stones are drawn by mass: a stone's sieve
size ``d`` has the density ``dP/dd`` of the curve between sieves (linear in
``log d``, as a grading chart is drawn); counted by number, each stone of
size ``d`` carries mass ``~ d^3``, so the number density is
``dP/dd / d^3``.

The curves are the mid-band of each standard's envelope (upper and lower
limits averaged per sieve):

* ``EN13450-31.5/50``: EN 13450:2013, railway ballast grading category A
  (31.5/50 mm): 63 mm 100 %, 50 mm 70-99 %, 40 mm 30-65 %, 31.5 mm 1-25 %,
  22.4 mm 0-3 %, 31.5 mm and below.
* ``AREMA-24``: AREMA Manual for Railway Engineering, Ch. 1, Table 1-2-2,
  size No. 24 (2 1/2"-3/4"): 76.2 mm 100 %, 63.5 mm 90-100 %, 38.1 mm 25-60 %,
  19.0 mm 0-10 %, 12.5 mm 0-5 %.
* ``AREMA-4A``: the same table, size No. 4A (2"-3/4"): 63.5 mm 100 %, 50.8 mm
  90-100 %, 38.1 mm 60-90 %, 25.4 mm 10-35 %, 19.0 mm 0-10 %, 9.5 mm 0-3 %.

A coarse-graining ``scale`` multiplies every size (fewer, larger stones in
the same region; the contact law is per contact and is not rescaled).
"""
from __future__ import annotations

import numpy as np

from loadshare.errors import InputError

#: name -> (sieve apertures in m, ascending; mass % passing, mid-band)
GRADINGS = {
    "EN13450-31.5/50": (np.array([22.4, 31.5, 40.0, 50.0, 63.0]) * 1e-3,
                        np.array([1.5, 13.0, 47.5, 84.5, 100.0])),
    "AREMA-24": (np.array([12.5, 19.0, 38.1, 63.5, 76.2]) * 1e-3,
                 np.array([2.5, 5.0, 42.5, 95.0, 100.0])),
    "AREMA-4A": (np.array([9.5, 19.0, 25.4, 38.1, 50.8, 63.5]) * 1e-3,
                 np.array([1.5, 5.0, 22.5, 75.0, 95.0, 100.0])),
}
DEFAULT_GRADING = "EN13450-31.5/50"


def grading_curve(name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(sieve_m, percent_passing)`` of a named grading (see module doc)."""
    if name not in GRADINGS:
        raise InputError(f"unknown grading {name!r} (known: {', '.join(GRADINGS)})", key="grading")
    d, p = GRADINGS[name]
    return d.copy(), p.copy()


def sample_sizes(name: str, n: int, rng, *, scale: float = 1.0, classes: int = 24) -> np.ndarray:
    """``n`` sieve sizes (m) drawn by number so that their mass follows the curve.

    The curve is cut into ``classes`` log-spaced size classes between its
    first and last sieve; class ``k`` has mass share ``dP_k`` and number
    weight ``dP_k / d_k^3`` (``d_k`` its geometric mid-size).  The fraction
    finer than the first sieve is taken at the first sieve.
    """
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise InputError(f"need a positive stone count, got {n!r}", key="n")
    if not scale > 0:
        raise InputError(f"must be positive, got {scale!r}", key="scale")
    d, p = grading_curve(name)
    edges = np.geomspace(d[0], d[-1], classes + 1)
    pe = np.interp(np.log(edges), np.log(d), p)
    mass = np.diff(pe)
    mass[0] += pe[0]
    mid = np.sqrt(edges[1:] * edges[:-1])
    w = mass / mid ** 3
    k = rng.choice(classes, size=n, p=w / w.sum())
    # uniform in log d within the class
    u = rng.uniform(0.0, 1.0, n)
    sizes = edges[k] * (edges[k + 1] / edges[k]) ** u
    return scale * sizes


def mass_passing(sizes, sieve_m) -> np.ndarray:
    """Mass % of stones (mass ~ size^3) with sieve size below each aperture: the
    sample's own sieve curve, to check it against the standard's."""
    s = np.asarray(sizes, dtype=float)
    m = s ** 3
    return np.array([100.0 * m[s <= a].sum() / m.sum() for a in np.atleast_1d(sieve_m)])
