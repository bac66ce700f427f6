"""Conversion of public-API inputs to plain SI floats/arrays, with validation.

Every public function of the project accepts plain numbers in SI (m, m/s, kg,
J/kg, s; angles in degrees) or astropy Quantities of any compatible unit.
astropy is imported only when a Quantity or a string with a unit is actually passed, so that
``fits`` imports fast. The conversion is the settings layer's (:mod:`breakups.settings`).
"""
from __future__ import annotations

import numpy as np

from breakups.settings import quantity


def to_si(value, unit: str, name: str):
    """Return ``value`` as a float64 scalar or array in ``unit`` (an astropy unit string).

    Quantities and strings with a unit ("10 km") are converted; plain numbers are taken to be in
    ``unit`` already (:func:`breakups.settings.quantity`). Raises ValueError naming ``name`` if
    the unit is incompatible.
    """
    return quantity(value, unit, name)


def positive(value, unit: str, name: str):
    """:func:`to_si`, then require every element finite and > 0."""
    v = to_si(value, unit, name)
    a = np.asarray(v)
    if a.size == 0:
        raise ValueError(f"{name} must not be empty")
    if not np.all(np.isfinite(a)) or np.any(a <= 0.0):
        raise ValueError(f"{name} must be finite and > 0{_unit(unit)}, got {_show(a)}")
    return v


def in_range(value, unit: str, name: str, low: float, high: float, *, include_high: bool = True):
    """:func:`to_si`, then require every element finite and in [low, high] (or [low, high))."""
    v = to_si(value, unit, name)
    a = np.asarray(v)
    ok = np.isfinite(a) & (a >= low) & ((a <= high) if include_high else (a < high))
    if a.size == 0 or not np.all(ok):
        bracket = "]" if include_high else ")"
        raise ValueError(f"{name} must be in [{low:g}, {high:g}{bracket}{_unit(unit)}, got {_show(a)}")
    return v


def _unit(unit: str) -> str:
    return f" {unit}" if unit else ""


def _show(a: np.ndarray) -> str:
    bad = a.ravel()
    if a.ndim == 0:
        return f"{float(a):g}"
    if bad.size <= 4:
        return np.array2string(bad, precision=6)
    return f"{bad.size} values, e.g. min {np.nanmin(bad):g}, max {np.nanmax(bad):g}"
