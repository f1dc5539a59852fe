"""The canonical campaign: one netCDF4 file per field campaign.

Layout (groups ``/sensors``, ``/signals/<stream>``, ``/vehicles``,
``/passages``, ``/provenance``, ``/quality``) is described in
``docs/architecture.md``; names and vocabularies are in :mod:`.layout`.
Values are SI (m, s, N, m s-2).  This package never imports ``loadshare``.
"""
from .access import passages_frame, sensors_frame, signal, streams, vehicles
from .build import (
    channel_coordinates, describe, passages_dataset, provenance_dataset, quality_dataset, sensors_dataset, vehicles_dataset,
)
from .errors import CampaignFileError, SchemaError
from .layout import QUANTITY_UNITS
from .store import open_campaign, save_campaign, write_passages
from .validate import Problem, validate, validate_passages

__all__ = [
    "open_campaign", "save_campaign", "write_passages", "validate", "validate_passages", "Problem",
    "signal", "sensors_frame", "passages_frame", "vehicles", "streams",
    "channel_coordinates", "describe", "sensors_dataset", "vehicles_dataset", "passages_dataset", "provenance_dataset", "quality_dataset",
    "CampaignFileError", "SchemaError", "QUANTITY_UNITS",
]
