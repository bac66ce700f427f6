"""Shared pytest fixtures.

Reference data sets are not part of the repository. Tests find them in
``../shared/data`` relative to the repository root (where CI puts them) or in the
folder named by the environment variable ``BREAKUPS_SHARED_DATA``; a test that
needs a file that is not there skips and says which file is missing.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def _shared_data_dir() -> Path:
    env = os.environ.get("BREAKUPS_SHARED_DATA")
    return Path(env) if env else REPO_ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data():
    """Return a function ``shared_data("boulder/x.dat") -> Path`` that skips when the file is missing."""
    root = _shared_data_dir()

    def get(relative: str) -> Path:
        path = root / relative
        if not path.exists():
            pytest.skip(f"reference data {relative!r} not found in {root} "
                        "(set BREAKUPS_SHARED_DATA to the folder holding ../shared/data)")
        return path

    return get


@pytest.fixture(autouse=True)
def _relation_registry():
    """Each test starts from the built-in relations: what one registers (``derived:...``, a test
    relation) does not show in another's list of available names."""
    from fits import relations

    saved = dict(relations._REGISTRY)
    yield
    relations._REGISTRY.clear()
    relations._REGISTRY.update(saved)
