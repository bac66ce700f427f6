"""Collisional evolution of the asteroid belt and its families, and the parent bodies of families.

* ``evolve(config, seeds=..., jobs=...)`` runs the Boltzmann-style Monte-Carlo collisional
  model (after the Boulder code, Morbidelli et al. 2009) of one or more populations sharing
  logarithmic size bins (:mod:`collisional.bins`): per step, collisions of every pair of bins
  drawn from P_i N_k N_l (D_k + D_l)^2 / 4 dt, each turned into a largest remnant, a largest
  fragment and a power-law tail by a ``fits`` relation (Sevecek et al. 2017, Eqs. 21-24, or
  Morbidelli et al. 2009; :mod:`collisional.fragmentation`, :mod:`collisional.outcomes`), with
  an exact mass budget, a small-size tail below the grid, dynamical decay and transport between
  populations (:mod:`collisional.evolution`). The outcome of one collision of a pair of bins is
  computed once per run; a step only draws the numbers of collisions. Seeds run in parallel
  processes with ``jobs``. ``read_run`` reads the HDF5 file (:mod:`collisional.io`); the inputs
  may be Boulder files (:mod:`collisional.boulder`, also the reader of Boulder's output).
* ``invert`` fits scaled simulated SFDs (Durda et al. 2007 runs) or a parametric relation to an
  observed family SFD for the parent-body diameter (:mod:`collisional.inverse`,
  :mod:`collisional.family`, :mod:`collisional.family_data`); ``find_interlopers`` flags members
  the breakup cannot have made (:mod:`collisional.interlopers`); :mod:`collisional.sensitivity`
  tabulates D_pb against albedo, completeness and library; ``age_family`` and ``invert_aged``
  age synthetic families in a collisional background and invert with the ageing in the loop
  (:mod:`collisional.ageing`).
"""

# --- parent-body inversion (family SFDs) --------------------------------------------------------
from collisional.family import SyntheticFamily, relation_family, scaled_family  # noqa: E402
from collisional.family_data import (  # noqa: E402
    SFDLibrary, SimulatedRun, diameter_from_h, load_observed, load_observed_members, load_sfd_library,
    run_from_fragments,
)
from collisional.inverse import InversionResult, RelationLibrary, invert  # noqa: E402
from collisional.interlopers import find_interlopers  # noqa: E402
from collisional.ageing import age_family, invert_aged  # noqa: E402


def __getattr__(name):
    # the collisional model (imports numba on first use, not at package import)
    if name == "evolve":
        from collisional.driver import evolve
        return evolve
    if name == "read_run":
        from collisional.io import read_run
        return read_run
    raise AttributeError(f"module 'collisional' has no attribute {name!r}")
