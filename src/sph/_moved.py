"""The module paths of the flat ``sph`` package before it was laid out by the paper's phases.

``import sph.config`` (and every other old path in :data:`MOVED`) still works: the old name is
bound to the new module itself, so classes, isinstance checks and pickles are the same objects.
Each old import warns once with a ``DeprecationWarning`` that names the new path.
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

_FRAGMENTATION = ("artificial_stress", "config", "damage", "eos", "equations", "initial", "integrator", "kernels",
                  "materials", "neighbours", "rheology", "snapshots", "state")

#: old module path -> new module path
MOVED = {**{f"sph.{m}": f"sph.fragmentation.{m}" for m in _FRAGMENTATION},
         "sph.diagnostics": "sph.handoff.diagnostics",
         "sph.nbody": "sph.reaccumulation.nbody",
         "sph.impact_cli": "sph.cli.impact",
         "sph.sweep_cli": "sph.cli.sweep"}


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, name, path=None, target=None):
        if name in MOVED:
            return importlib.util.spec_from_loader(name, self)
        return None

    def create_module(self, spec):
        new = MOVED[spec.name]
        warnings.warn(f"{spec.name} moved to {new}; import it from there", DeprecationWarning, stacklevel=3)
        return importlib.import_module(new)

    def exec_module(self, module):
        """The new module is already executed."""


def install() -> None:
    """Put the alias finder in front of ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _Alias) for f in sys.meta_path):
        sys.meta_path.insert(0, _Alias())
