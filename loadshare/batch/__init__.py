"""Many campaigns at once, each one task on a ``dask.distributed`` cluster.

Takes campaign folders (field format) or campaign netCDF files; gives, in
one results folder, a subfolder per campaign (campaign file where it was
ingested, ``share.json``, ``loop.json``, ``report.html``, ``result.json``),
the tidy table of every campaign (:mod:`.table`, netCDF and CSV) and an
index page (:mod:`.index`).

A campaign is done when its ``result.json`` says so; it is skipped on a
rerun while the fingerprint of its inputs (:func:`.tasks.fingerprint`) and
of the settings is unchanged.  A campaign that fails is recorded with its
one-line error and does not stop the others.
"""
from loadshare.batch.tasks import BatchSettings, fingerprint, run_campaign

__all__ = ["BatchSettings", "fingerprint", "run_campaign"]
