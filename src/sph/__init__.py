"""Solid-body SPH fragmentation, hand-off to spheres and gravitational reaccumulation.

One subpackage per phase of Sevecek et al. (2017):

- :mod:`sph.fragmentation`: Section 2.1, the SPH solver run to t_handoff;
- :mod:`sph.handoff`: Section 2.2, SPH particles to solid spheres;
- :mod:`sph.reaccumulation`: Section 2.3, N-body reaccumulation with perfect merging on REBOUND;
- :mod:`sph.catalog`: Section 3, the fragment catalog (M_lr, M_lf, q, SFD, speeds).

Around them: :mod:`sph.pipeline` chains the four stages of one impact (``run_impact``),
:mod:`sph.sweep` runs a grid of impacts, :mod:`sph.synthetic` builds model states for tests and
benchmarks, and :mod:`sph.cli` holds the ``breakups sph``, ``impact`` and ``sweep`` commands.
The flat module paths of earlier versions (``sph.config``, ``sph.nbody``, ...) still import,
with a ``DeprecationWarning`` (:mod:`sph._moved`).
"""

import os as _os

# numba's OpenMP threads spin at every parallel-region barrier by default; on a shared
# or oversubscribed machine that costs milliseconds per call (measured: 10 ms instead of
# 4 us for a tiny prange loop with two busy neighbours). Sleeping waits cost ~10 us per
# region on a quiet machine, negligible against the solver's work. A user's own setting
# wins; this must happen before numba's first parallel call (it reads it at start-up).
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from sph import _moved  # noqa: E402

_moved.install()

from sph.catalog.fragments import read_catalog  # noqa: E402  (the fragment-catalog reader, docs/catalog.md)

__all__ = ["read_catalog"]
