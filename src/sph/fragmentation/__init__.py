"""Section 2.1 of Sevecek et al. (2017): the fragmentation phase, solid-body SPH to t_handoff.

The room, read from the top down:

- :mod:`~sph.fragmentation.config`: the scene, material, physics and numerics of one run
  (``FragmentationConfig``), read from TOML;
- :mod:`~sph.fragmentation.materials`: Table 1 (basalt);
- the equations: :mod:`~sph.fragmentation.eos` (Tillotson), :mod:`~sph.fragmentation.rheology`
  (von Mises or Drucker-Prager yielding, Hooke's law), :mod:`~sph.fragmentation.damage`
  (Grady-Kipp with Weibull flaws), :mod:`~sph.fragmentation.kernels` (M4),
  :mod:`~sph.fragmentation.equations` (the pair loop), :mod:`~sph.fragmentation.artificial_stress`;
- the solver: :mod:`~sph.fragmentation.state` (struct of arrays),
  :mod:`~sph.fragmentation.neighbours` (cell list), :mod:`~sph.fragmentation.initial` (HCP
  lattice spheres, Appendix A), :mod:`~sph.fragmentation.integrator` (predictor-corrector with
  step control and divergence diagnosis);
- :mod:`~sph.fragmentation.runner`: one run with snapshots, checkpoints and resume, written by
  :mod:`~sph.fragmentation.snapshots`.

    from sph.fragmentation import FragmentationConfig, run
    state = run(FragmentationConfig())
"""
from sph.fragmentation.config import FragmentationConfig, Scene
from sph.fragmentation.integrator import SimulationError
from sph.fragmentation.runner import FragmentationRun, Paths, prepare, run

__all__ = ["FragmentationConfig", "FragmentationRun", "Paths", "Scene", "SimulationError", "prepare", "run"]
