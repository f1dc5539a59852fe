"""Stage 2, passages: a campaign -> its train passages, found from the data.

Takes an opened campaign (its sleeper displacement, and rail-seat load
where there is one) and gives :class:`~loadshare.passages.finder.Passage`
objects: time window, direction, speed profile, consist and every axle's
time over every instrumented sleeper.

Modules: :mod:`~loadshare.passages.sleepers` (sleeper displacement from its
transducers), :mod:`~loadshare.passages.axles` (kinematics, the train's
signature, axle detection), :mod:`~loadshare.passages.consist_alignment`
(axles -> vehicles) and :mod:`~loadshare.passages.finder` (the whole
search, and the ``/passages`` group).
"""
from loadshare.passages.finder import (Passage, annotate, find_passages, get_passages,
                                       passages_dataset, passages_table)

__all__ = ["Passage", "annotate", "find_passages", "get_passages", "passages_dataset",
           "passages_table"]
