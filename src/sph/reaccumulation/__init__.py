"""Section 2.3 of Sevecek et al. (2017): gravitational reaccumulation of the spheres on REBOUND.

- :mod:`~sph.reaccumulation.nbody`: the ``Reaccumulation`` run (leapfrog, tree gravity,
  collision search, the checks and the main loop) and its result.
- :mod:`~sph.reaccumulation.settings`: ``ReaccumulationSettings``, the numerics.
- :mod:`~sph.reaccumulation.collisions`: perfect merging or merge-or-bounce, and the spins.
- :mod:`~sph.reaccumulation.exemptions`: the overlapping pairs the contact rule lets pass.
- :mod:`~sph.reaccumulation.escape`: escapers and ballistic bodies.
- :mod:`~sph.reaccumulation.checkpoint`: the HDF5 checkpoints a run resumes from.
"""
from sph.reaccumulation.nbody import Reaccumulation, ReaccumulationResult, reaccumulate
from sph.reaccumulation.settings import COLLISION_MODELS, ReaccumulationSettings

__all__ = ["COLLISION_MODELS", "Reaccumulation", "ReaccumulationResult", "ReaccumulationSettings", "reaccumulate"]
