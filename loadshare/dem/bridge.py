"""The names of the former one-module DEM bridge, kept importable.

The DEM stage is split by responsibility: :mod:`.load_history` (campaign
rail-seat load -> sleeper force), :mod:`.sphere_slice` (the sphere slice
behind ``loadshare dem run``), :mod:`.validation` (peaks, errors, RMSE),
:mod:`.grading`, :mod:`.bed` (the clump bed), :mod:`.dem_loop`.
"""
from loadshare.dem.load_history import passage_histories, wheel_times_from_load
from loadshare.dem.sphere_slice import BallastBedConfig, simulate_ballast_bed
from loadshare.dem.validation import G0, compare, format_comparison

__all__ = ["G0", "BallastBedConfig", "compare", "format_comparison", "passage_histories",
           "simulate_ballast_bed", "wheel_times_from_load"]
