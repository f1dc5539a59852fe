"""The loop's BLAS is held to one thread inside the block and given back after."""
import numpy as np
from threadpoolctl import threadpool_info

from loadshare.loop._threads import single_blas_thread


def _blas_threads():
    return {(p["filepath"], p["num_threads"]) for p in threadpool_info() if p["user_api"] == "blas"}


def test_every_blas_is_on_one_thread_inside_and_restored_after():
    np.ones((8, 8)) @ np.ones((8, 8))  # numpy's BLAS is loaded
    before = _blas_threads()
    assert before, "no BLAS found in the process"
    with single_blas_thread():
        assert {n for _, n in _blas_threads()} == {1}
    assert _blas_threads() == before
