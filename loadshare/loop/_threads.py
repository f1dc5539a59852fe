"""Run the loop's many small linear-algebra calls on one BLAS thread.

The loop evaluates its model thousands of times on tall, thin arrays; a
threaded BLAS spends more time waking and synchronising its threads than
computing on them, and on a busy machine it halves the loop's speed.  This
sets the bundled OpenBLAS libraries (numpy's and scipy's) to one thread for
the duration of a ``with`` block and restores the previous count; where the
libraries cannot be found it does nothing.
"""
from __future__ import annotations

import contextlib
import ctypes
import glob
import os


def _libraries():
    out = []
    try:
        import numpy
        import scipy
    except ImportError:  # pragma: no cover
        return out
    for pkg in (numpy, scipy):
        folder = os.path.join(os.path.dirname(os.path.dirname(pkg.__file__)), pkg.__name__ + ".libs")
        for path in glob.glob(os.path.join(folder, "*openblas*")):
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for suffix in ("64_", ""):
                get = getattr(lib, f"scipy_openblas_get_num_threads{suffix}", None)
                put = getattr(lib, f"scipy_openblas_set_num_threads{suffix}", None)
                if get is not None and put is not None:
                    out.append((get, put))
                    break
    return out


_LIBS = None


@contextlib.contextmanager
def single_blas_thread():
    global _LIBS
    if _LIBS is None:
        _LIBS = _libraries()
    saved = []
    for get, put in _LIBS:
        try:
            saved.append((put, int(get())))
            put(1)
        except (OSError, ValueError):  # pragma: no cover
            continue
    try:
        yield
    finally:
        for put, n in saved:
            put(n)
