"""Section 3 of Sevecek et al. (2017): the fragment catalog of one impact and its statistics.

- :mod:`~sph.catalog.fragments`: the ``Catalog`` (largest remnant, largest fragment, SFD fits,
  ejection speeds and angles), built from the reaccumulation and written to HDF5
  (docs/catalog.md).
- :mod:`~sph.catalog.plots`: its figures (the SFD with its sound fits, Figs. 2 and 3).
"""
from sph.catalog.fragments import (Catalog, CatalogSettings, ImpactGeometry, build_catalog,
                                   largest_remnant_exists, read_catalog)

__all__ = ["Catalog", "CatalogSettings", "ImpactGeometry", "build_catalog", "largest_remnant_exists",
           "read_catalog"]
