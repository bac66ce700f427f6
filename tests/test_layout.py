"""The sph package laid out by the paper's phases: the rooms export their names, and the flat
module paths of earlier versions still import (the same module objects), with a warning."""
import importlib
import sys
import warnings

import pytest

from sph._moved import MOVED


@pytest.mark.parametrize("old, new", sorted(MOVED.items()))
def test_old_module_paths_import_as_the_new_modules_with_a_warning(old, new):
    sys.modules.pop(old, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        module = importlib.import_module(old)
    assert module is importlib.import_module(new)
    assert any(issubclass(w.category, DeprecationWarning) and new in str(w.message) for w in caught)


def test_each_phase_is_a_room_with_its_public_names():
    import sph
    import sph.catalog
    import sph.fragmentation
    import sph.handoff
    import sph.reaccumulation

    assert sph.read_catalog is sph.catalog.read_catalog
    for room, names in ((sph.fragmentation, ("FragmentationConfig", "Scene", "run", "prepare", "FragmentationRun")),
                        (sph.handoff, ("handoff", "HandoffSettings", "Bodies", "contact_pairs", "merge_contacts")),
                        (sph.reaccumulation, ("Reaccumulation", "ReaccumulationSettings", "reaccumulate")),
                        (sph.catalog, ("Catalog", "CatalogSettings", "build_catalog", "read_catalog"))):
        for name in names:
            assert name in room.__all__ and getattr(room, name) is not None
    # the old flat names reached through the old paths are the same objects
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from sph.config import FragmentationConfig
        from sph.nbody import Reaccumulation
    assert FragmentationConfig is sph.fragmentation.FragmentationConfig
    assert Reaccumulation is sph.reaccumulation.Reaccumulation
