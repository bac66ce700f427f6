"""Atomic file writes: write to a temporary file beside the target, then ``os.replace``.

    with atomic_path("catalog.h5") as tmp:
        write_everything(tmp)        # a crash here leaves any old catalog.h5 untouched

A reader never sees a half-written file, and a crash loses nothing that was finished.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None):
    """Yield a temporary path in the target's folder; move it onto ``path`` if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix if suffix is not None else path.suffix,
                               dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def save_figure(fig, path, dpi=None) -> Path:
    """Write a matplotlib figure to ``path`` as PNG (at ``dpi``, default matplotlib's), atomically
    (:func:`atomic_path`), and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, format="png", dpi=dpi)
    finally:
        plt.close(fig)
    return path
