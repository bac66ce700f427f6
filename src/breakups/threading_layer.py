"""Numba's threading layer for the processes the ``breakups`` command runs.

Numba picks TBB first when a TBB library is present. With some oneTBB builds, on machines with
CPU limits or under load, a process that has used TBB can hang at exit in ``tbb::finalize``
after all its work is written (numba/numba#10556; seen here twice with Debian's libtbb 2021.8).
The command therefore prefers GNU OpenMP (thread-safe; our worker processes are spawned, so its
unsafety under ``fork`` does not apply), then TBB, then numba's own workqueue. The preference
goes into the environment too, so the sweep's and ``evolve --jobs``' spawned workers inherit it.
A user's ``NUMBA_THREADING_LAYER`` or ``NUMBA_THREADING_LAYER_PRIORITY`` wins.
"""
from __future__ import annotations

import os

PRIORITY = ("omp", "tbb", "workqueue")


def prefer_openmp() -> None:
    """Make numba try OpenMP before TBB in this process and its children, unless the user chose."""
    if "NUMBA_THREADING_LAYER" in os.environ or "NUMBA_THREADING_LAYER_PRIORITY" in os.environ:
        return
    os.environ["NUMBA_THREADING_LAYER_PRIORITY"] = " ".join(PRIORITY)
    import numba

    numba.config.THREADING_LAYER_PRIORITY = list(PRIORITY)
