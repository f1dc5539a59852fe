"""Checkpoints: save a running simulation and resume a killed run.

A checkpoint is one ``.npz`` file holding every array of
``sim.state_arrays()`` (positions, velocities, rotations, contact histories,
boundary states...) bit for bit, plus a JSON header (``__meta__``) with the
simulated time (s), the step counter, the array names, and a SHA-256 digest
of the array bytes, so a damaged file is refused instead of silently
resumed.

Writing is atomic: the file is written under a temporary name in the same
folder, flushed to disk (``fsync``), then renamed over the previous
checkpoint; a run killed at any moment leaves either the old or the new
checkpoint, never a partial one.

The Python objects that describe the set-up (materials, contact laws, walls,
fixes) are not pickled: a resumed run rebuilds the simulation with the same
script, then :func:`restore_checkpoint` overwrites its state.  Because the
state is restored exactly, the continuation repeats the uninterrupted run's
arithmetic; :func:`run_with_checkpoints` wraps the pattern (resume if a
checkpoint exists, advance in segments, checkpoint after each).
"""
from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path

import numpy as np

from ._files import atomic_path
from .errors import DemInputError

FORMAT = "dem_core-checkpoint"
VERSION = 1


class CheckpointError(DemInputError):
    """A checkpoint file is missing, damaged or does not fit the simulation."""


def _digest(arrays: dict) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_checkpoint(sim, path, *, extra: dict | None = None) -> Path:
    """Write the simulation's full state to ``path`` atomically.

    Parameters
    ----------
    sim : dem_core.Simulation
        Needs ``state_arrays()``, ``time`` (s) and ``step_count``.
    path : str or Path
        Destination (conventionally ``*.npz``).
    extra : dict, optional
        JSON-serialisable values stored in the header (e.g. the driver's
        own counters); returned by :func:`load_checkpoint`.
    """
    path = Path(path)
    arrays = {k: np.asarray(v) for k, v in sim.state_arrays().items()}
    for k in arrays:
        if k.startswith("__"):
            raise CheckpointError(f"state array name {k!r} is reserved", key="state_arrays")
        if arrays[k].dtype == object:
            raise CheckpointError(f"state array {k!r} holds Python objects", key="state_arrays")
    meta = {"format": FORMAT, "version": VERSION, "time": float(sim.time),
            "step_count": int(sim.step_count), "arrays": sorted(arrays),
            "sha256": _digest(arrays), "extra": extra or {}}
    payload = dict(arrays)
    payload["__meta__"] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    with atomic_path(path, fsync=True) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **payload)
    return path


def load_checkpoint(path) -> tuple[dict, dict]:
    """Read a checkpoint: returns ``(arrays, meta)``; ``meta`` has ``time``
    (s), ``step_count`` and ``extra``.  Raises :class:`CheckpointError` if the
    file is missing, not a checkpoint, or its digest does not match."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint file {path}", key="path")
    try:
        with np.load(path, allow_pickle=False) as z:
            if "__meta__" not in z.files:
                raise CheckpointError(f"{path} is not a dem_core checkpoint", key="path")
            meta = json.loads(bytes(z["__meta__"]).decode("utf-8"))
            arrays = {k: z[k] for k in z.files if k != "__meta__"}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, io.UnsupportedOperation) as exc:
        raise CheckpointError(f"{path} is damaged or not a checkpoint ({exc})", key="path") from exc
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a dem_core checkpoint", key="path")
    if int(meta.get("version", -1)) > VERSION:
        raise CheckpointError(f"{path} has checkpoint version {meta['version']}, newer than "
                              f"this dem_core reads ({VERSION})", key="path")
    if sorted(arrays) != meta["arrays"] or _digest(arrays) != meta["sha256"]:
        raise CheckpointError(f"{path} is damaged (digest mismatch)", key="path")
    return arrays, meta


def restore_checkpoint(sim, path) -> dict:
    """Overwrite ``sim``'s state with the checkpoint at ``path``.

    ``sim`` must have been built by the same set-up (same materials, walls,
    particle count); its ``load_state_arrays`` checks the arrays.  Returns
    the checkpoint's ``meta`` (``time``, ``step_count``, ``extra``)."""
    arrays, meta = load_checkpoint(path)
    current = sim.state_arrays()
    missing = sorted(set(current) - set(arrays))
    if missing:
        raise CheckpointError(f"checkpoint lacks state arrays {missing}: written by another "
                              "set-up or dem_core version", key="path")
    sim.load_state_arrays(arrays)
    # the simulation restores its own clock from its state arrays when it
    # keeps it there; otherwise set it from the header
    if float(sim.time) != meta["time"] or int(sim.step_count) != meta["step_count"]:
        _set_clock(sim, meta["time"], meta["step_count"])
    if float(sim.time) != meta["time"] or int(sim.step_count) != meta["step_count"]:
        raise CheckpointError("simulation clock could not be restored", key="path")
    return meta


def _set_clock(sim, t: float, steps: int) -> None:
    for name, val in (("time", t), ("step_count", steps)):
        try:
            setattr(sim, name, val)
        except AttributeError:
            setattr(sim, "_" + name, val)


def run_with_checkpoints(sim, steps: int, path, *, every: int, dt: float | None = None,
                         resume: bool = True, on_segment=None) -> dict:
    """Advance ``sim`` to step ``steps`` (counted from step 0 of the set-up),
    writing a checkpoint to ``path`` every ``every`` steps.

    With ``resume`` and an existing checkpoint, the state is restored first
    and only the remaining steps are run: killing the process and calling
    this again with the same arguments finishes the run with the same
    result as an uninterrupted one.  ``dt`` (s) defaults to the simulation's
    own.  ``on_segment(sim)`` is called after each checkpoint.  Returns
    ``{"resumed_from": step or None, "checkpoints": count}``.
    """
    if every < 1:
        raise DemInputError(f"must be >= 1, got {every!r}", key="every")
    if steps < 0:
        raise DemInputError(f"must be >= 0, got {steps!r}", key="steps")
    path = Path(path)
    resumed = None
    if resume and path.exists():
        meta = restore_checkpoint(sim, path)
        resumed = meta["step_count"]
    if dt is None:
        dt = float(sim.dt)
    written = 0
    while int(sim.step_count) < steps:
        # segment boundaries at multiples of ``every`` so that a resumed run
        # cuts the time axis where the uninterrupted run did
        nxt = min(steps, (int(sim.step_count) // every + 1) * every)
        sim.run(steps=nxt - int(sim.step_count), dt=dt, progress=False)
        save_checkpoint(sim, path)
        written += 1
        if on_segment is not None:
            on_segment(sim)
    return {"resumed_from": resumed, "checkpoints": written}
