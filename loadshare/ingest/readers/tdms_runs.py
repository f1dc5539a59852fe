"""Where a TDMS channel's samples lie in its file, read slice by slice.

npTDMS reads a slice of a channel by reading every TDMS chunk the slice
touches, whole, and trimming it.  A logger that writes a file as one
segment of one chunk per channel (as continuous logging can) then has each
slice cost the whole channel, in float64: memory and time grow with the
length of the log.  Here the metadata npTDMS has parsed (its segments and
their objects) give, per channel, the runs of samples stored one after
another: ``(count, byte offset)``; a slice of samples is then one
seek and one read per run it touches, of exactly its own bytes.  The values
are the bytes npTDMS would decode, with the same dtype and byte order.

Anything this does not describe (DAQmx raw data, interleaved data,
unsized types in a segment, a scaled channel, a layout it cannot account
for) returns ``None``
from :func:`sample_reader`, and the caller keeps npTDMS's own slicing.
"""
from __future__ import annotations

import numpy as np

_RAW_DATA = 1 << 3  # kTocRawData
_INTERLEAVED = 1 << 5  # kTocInterleavedData
_BIG_ENDIAN = 1 << 6  # kTocBigEndian


class Unsupported(Exception):
    """The channel's layout is not one this module reads: use npTDMS."""


def _runs(segments, path):
    """``(count, offset, dtype)`` of each run of the channel ``path``, in sample order."""
    for seg in segments:
        if not seg.toc_mask & _RAW_DATA:
            continue
        obj = seg.get_segment_object(path)
        if obj is None or not obj.has_data or obj.number_values == 0:
            continue
        if seg._have_daqmx_objects():
            raise Unsupported("DAQmx raw data")
        objs = seg._get_data_objects()
        if any(o.data_type.size is None or o.data_type.nptype is None for o in objs):
            raise Unsupported("unsized or non-numeric data in the segment")
        idx = next(i for i, o in enumerate(objs) if o.path == path)
        dtype = np.dtype(obj.data_type.nptype).newbyteorder(">" if seg.toc_mask & _BIG_ENDIAN else "<")
        override = seg.final_chunk_lengths_override
        if seg.toc_mask & _INTERLEAVED:
            raise Unsupported("interleaved data")  # npTDMS reads the segment whole: rare in loggers' files
        chunk = seg._get_chunk_size()
        for k in range(seg.num_chunks):
            last = override is not None and k == seg.num_chunks - 1
            counts = [override.get(o.path, 0) if last else o.number_values for o in objs]
            before = sum(o.data_type.size * c for o, c in zip(objs[:idx], counts[:idx]))
            if counts[idx]:
                yield counts[idx], seg.data_position + k * chunk + before, dtype


class SampleReader:
    """Samples ``a .. b`` of one channel as float64, for increasing, adjacent ``a``."""

    def __init__(self, fh, runs):
        self._fh = fh
        self._runs = runs
        self._run = None
        self._run_start = 0  # sample index of the current run's first sample

    def read(self, a, b):
        out = np.empty(b - a, dtype=np.float64)
        i = a
        while i < b:
            if self._run is None or i >= self._run_start + self._run[0]:
                if self._run is not None:
                    self._run_start += self._run[0]
                self._run = next(self._runs, None)
                if self._run is None:
                    raise EOFError("the channel's segments hold fewer samples than its length")
                continue
            count, offset, dtype = self._run
            j = min(b, self._run_start + count)
            self._fh.seek(offset + (i - self._run_start) * dtype.itemsize)
            piece = out[i - a: j - a]
            if dtype == np.float64:  # native doubles: read in place
                got = self._fh.readinto(memoryview(piece).cast("B"))
                if got != piece.nbytes:
                    raise EOFError("truncated TDMS data")
            else:
                raw = self._fh.read((j - i) * dtype.itemsize)
                if len(raw) != (j - i) * dtype.itemsize:
                    raise EOFError("truncated TDMS data")
                piece[:] = np.frombuffer(raw, dtype=dtype)
            i = j
        return out


def sample_reader(tdms_file, channel, fh):
    """A :class:`SampleReader` of ``channel`` (an npTDMS channel of the
    opened ``tdms_file``) reading from the binary file ``fh``, or None where
    its layout is not one this module reads."""
    from nptdms import scaling

    try:
        if scaling.get_scaling(channel.properties, tdms_file[channel.group_name].properties,
                               tdms_file.properties) is not None:
            return None
        segments = tdms_file._reader._segments
        total = sum(r[0] for r in _runs(segments, channel.path))
        if total != len(channel):
            return None
        return SampleReader(fh, _runs(segments, channel.path))
    except (Unsupported, AttributeError, TypeError, KeyError, StopIteration):
        return None
