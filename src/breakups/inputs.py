"""Opening the files a user names: errors of one line that name the file and what it should hold.

A binary file given where a text table or TOML is expected, or a truncated or non-HDF5 file
given where an HDF5 file is expected, raises ValueError (a missing file FileNotFoundError)
instead of the decoder's or HDF5 library's message, which names neither.
"""
from __future__ import annotations

import contextlib
from pathlib import Path


def read_text(path, what: str) -> str:
    """The text of ``path``; ``what`` says what it should be (e.g. "a TOML configuration")."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file; expected {what}")
    if path.is_dir():
        raise ValueError(f"{path}: a directory, not {what}")
    try:
        return path.read_text()
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a text file (byte {exc.start} is not UTF-8); expected {what}") from None


@contextlib.contextmanager
def open_hdf5(path, what: str):
    """``h5py.File(path, "r")``, with a one-line ValueError when the file is not readable HDF5."""
    import h5py

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file; expected {what}")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        text = str(exc)
        reason = text[text.find("(") + 1:text.rfind(")")] if "(" in text else text
        raise ValueError(f"{path}: not a readable HDF5 file ({reason}); expected {what}") from None
    with f:
        yield f


def check_overwritable(path, fmt: str, what: str) -> None:
    """ValueError if ``path`` exists but is not an HDF5 file of ``format`` attribute ``fmt`` (``what``):
    an output that would replace a foreign or broken file is refused, not written over."""
    path = Path(path)
    if not path.exists():
        return
    found = hdf5_format(path) if path.is_file() else None
    if found != fmt:
        kind = "not a readable HDF5 file" if found is None else f"a file of format {found!r}"
        raise ValueError(f"{path} exists and is {kind}, not {what}; it is left as it is: choose another "
                         "output or remove it")


def hdf5_format(path) -> str | None:
    """The ``format`` attribute of an existing HDF5 file, "" if it has none; None if ``path``
    is not a readable HDF5 file."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            fmt = f.attrs.get("format", "")
    except OSError:
        return None
    return fmt.decode() if isinstance(fmt, bytes) else str(fmt)
