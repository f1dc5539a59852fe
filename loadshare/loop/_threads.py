"""Run the loop's many small linear-algebra calls on one BLAS thread.

The loop evaluates its model thousands of times on tall, thin arrays; a
threaded BLAS spends more time waking and synchronising its threads than
computing on them, and on a busy machine it halves the loop's speed.
threadpoolctl finds every BLAS loaded in the process (OpenBLAS, MKL, BLIS,
a system or conda build as well as the wheels' bundled OpenBLAS), sets it
to one thread for the duration of a ``with`` block and restores the
previous count.
"""
from __future__ import annotations

from threadpoolctl import threadpool_limits


def single_blas_thread():
    """Context manager: every BLAS of the process on one thread inside the block."""
    return threadpool_limits(limits=1, user_api="blas")
