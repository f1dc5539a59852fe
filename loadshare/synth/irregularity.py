"""Vertical rail roughness: a random profile with a power-law spectrum.

One-sided wavenumber PSD (``kappa = 1/lambda`` [1/m])::

    S(kappa) = S0 kappa^-3     for 1/lambda_max <= kappa <= 1/lambda_min

(the slope of measured rail/wheel roughness spectra in the 1 cm – 1 m
band: the amplitude spectrum falls with wavenumber), with ``S0`` set by the
RMS ``r_rms`` [m] of the profile.  The default band is 1–12 cm (short-pitch
roughness, 100 Hz – 1.2 kHz at 45 km/h): it drives the ballast accelerations
while longer waves would add a dynamic part to the sleeper displacements,
which the campaign must keep quasi-static.  The profile is
synthesised by random phases on an FFT grid and is the same for every
passage of a campaign (it belongs to the track).
"""
from __future__ import annotations

import numpy as np


def rail_roughness(rng: np.random.Generator, x0: float, length: float, dx: float, rms_m: float,
                   lambda_min: float, lambda_max: float) -> np.ndarray:
    """Profile [m] on the grid ``x0 + dx * arange(n)`` covering ``length``."""
    n = int(np.ceil(length / dx)) + 2
    nfft = 1 << int(np.ceil(np.log2(max(n, 16))))
    kappa = np.fft.rfftfreq(nfft, dx)
    band = (kappa >= 1.0 / lambda_max) & (kappa <= 1.0 / lambda_min)
    amp = np.zeros_like(kappa)
    amp[band] = kappa[band] ** -1.5
    spec = amp * (rng.standard_normal(kappa.size) + 1j * rng.standard_normal(kappa.size))
    r = np.fft.irfft(spec, nfft)[:n]
    s = np.std(r)
    if s == 0 or rms_m == 0:
        return np.zeros(n)
    return (r - r.mean()) * (rms_m / s)
