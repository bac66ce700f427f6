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


#: The figure formats :func:`save_figure` writes, by the path's suffix (lower case).
FIGURE_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}


def figure_format(path) -> str:
    """The format :func:`save_figure` writes ``path`` in: its suffix's (``.png``, ``.pdf``, ``.svg``,
    any case), PNG when it has no suffix; a ValueError for any other suffix."""
    suffix = Path(path).suffix
    if not suffix:
        return "png"
    try:
        return FIGURE_FORMATS[suffix.lower()]
    except KeyError:
        raise ValueError(f"cannot write a figure to {str(path)!r}: unknown suffix {suffix!r} "
                         f"(allowed: {', '.join(FIGURE_FORMATS)}, or none for PNG)") from None


def save_figure(fig, path, dpi=None, *, close: bool = True) -> Path:
    """Write a matplotlib figure to ``path`` in the format its suffix names (:func:`figure_format`:
    PNG, PDF or SVG; PNG without a suffix) at ``dpi`` (default matplotlib's), atomically
    (:func:`atomic_path`), and close it (unless ``close`` is false). An unknown suffix raises
    ValueError before anything is written."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        fmt = figure_format(path)
        with atomic_path(path, suffix=f".{fmt}") as tmp:
            fig.savefig(tmp, format=fmt, dpi=dpi)
    finally:
        if close:
            plt.close(fig)
    return path
