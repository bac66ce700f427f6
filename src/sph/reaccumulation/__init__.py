"""Section 2.3 of Sevecek et al. (2017): gravitational reaccumulation of the spheres on REBOUND.

- :mod:`~sph.reaccumulation.nbody`: the ``Reaccumulation`` run (leapfrog, tree gravity,
  collision search, perfect merging or merge-or-bounce), its settings and its result.
"""
from sph.reaccumulation.nbody import (COLLISION_MODELS, Reaccumulation, ReaccumulationResult,
                                      ReaccumulationSettings, reaccumulate)

__all__ = ["COLLISION_MODELS", "Reaccumulation", "ReaccumulationResult", "ReaccumulationSettings", "reaccumulate"]
