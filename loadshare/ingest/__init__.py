"""Stage 1, ingest: raw field logs -> one canonical campaign netCDF file.

Takes a campaign folder (``campaign.toml``, ``sensors.csv``, ``runs.csv``,
CSV and TDMS logs, see the field format) and gives a self-describing
netCDF campaign (:mod:`data_schema`): signals in physical SI units on one
clock, the channel map, quality findings and provenance.

Modules: :mod:`~loadshare.ingest.manifest` (the folder's declarations),
:mod:`~loadshare.ingest.consist` (the consist grammar the manifest uses),
:mod:`~loadshare.ingest.readers` (one reader per log format),
:mod:`~loadshare.ingest.log_units`, :mod:`~loadshare.ingest.findings`,
:mod:`~loadshare.ingest.missing_runs` (quality), and
:mod:`~loadshare.ingest.campaign_writer` (the streamed writer).
"""
from loadshare.ingest.campaign_writer import ingest_campaign

__all__ = ["ingest_campaign"]
