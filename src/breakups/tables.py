"""Plain-text tables: the comment convention shared by every loader of ../shared/data formats.

Lines that are blank or start with ``#`` or ``/*`` (the Boulder code's and Durda et al.'s
comment styles) carry no data.
"""
from __future__ import annotations

from collections.abc import Iterator

COMMENT_PREFIXES = ("#", "/*")


def data_lines(path) -> Iterator[tuple[int, str]]:
    """Yield ``(line number, stripped text)`` of the data lines of a text table (1-based numbers,
    for error messages that point at the offending row)."""
    from breakups.inputs import read_text

    for lineno, line in enumerate(read_text(path, "a text table").splitlines(), 1):
        text = line.strip()
        if text and not text.startswith(COMMENT_PREFIXES):
            yield lineno, text
