"""Stage 6, DEM: a measured rail-seat load -> a discrete element ballast bed under it.

Takes a campaign (one sleeper's rail-seat load history, its measured
displacement and ballast acceleration) and gives a :mod:`dem_core` run of
a ballast bed driven by that load, compared with the measurement.
:mod:`dem_core` knows physics only; this stage knows campaigns.
"""

from loadshare.dem.api import DemValidation, validate  # noqa: E402

__all__ = ["DemValidation", "validate"]
