"""The summary table of a sweep (``DIR/summary.csv`` of ``breakups sweep``): columns, units, I/O.

One row per run; ``#`` lines first (code version, grid, units), then a header naming each
column with its unit in brackets (``d_pb [m]``), then the rows (NaN where a value does not exist).
Written by :mod:`sph.sweep`, read by :func:`fits.derive.derive_from_summary`.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from breakups.atomic import atomic_path

#: the columns and their units ("" for none; m_lr, m_lf are fractions of the parent body's mass)
COLUMNS = {"name": "", "d_pb": "m", "d_proj": "m", "v_imp": "m/s", "phi": "deg", "q_ratio": "Q/Q*_D",
           "q_eff_ratio": "Q_eff/Q*_D", "m_lr": "M_lr/M_pb", "m_lf": "M_lf/M_pb", "q": "", "n_fragments": "",
           "status": "", "wall_s": "s", "diagnosis": ""}
_TEXT = ("name", "status", "diagnosis")


def write_summary(path, rows, header=()) -> None:
    """Write summary rows (dicts with :data:`COLUMNS`) to ``path`` atomically, units in the header."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        for line in header:
            fh.write(line + "\n")
        w = csv.writer(fh)
        w.writerow([f"{k} [{u}]" if u else k for k, u in COLUMNS.items()])
        for r in rows:
            w.writerow([repr(r[k]) if isinstance(r[k], float) else r[k] for k in COLUMNS])


def read_summary(path) -> dict:
    """Read a summary.csv: {column: array} (floats; name, status, diagnosis as str; n_fragments int)."""
    from breakups.inputs import read_text

    path = Path(path)
    lines = [line for line in read_text(path, "a sweep summary.csv").splitlines(keepends=True)
             if not line.startswith("#")]
    reader = csv.reader(lines)
    try:
        head = [h.split(" [")[0] for h in next(reader)]
    except StopIteration:
        raise ValueError(f"{path}: empty, not a sweep summary") from None
    missing = [k for k in COLUMNS if k not in head]
    if missing:
        raise ValueError(f"{path}: not a sweep summary, missing column(s) {', '.join(missing)}")
    body = list(reader)
    out = {}
    for k in COLUMNS:
        col = [row[head.index(k)] for row in body]
        try:
            out[k] = (np.array(col, dtype=str) if k in _TEXT else
                      np.array(col, dtype=int if k == "n_fragments" else float))
        except ValueError:
            raise ValueError(f"{path}: column {k} holds a value that is not a number") from None
    return out
