"""Conversion of public-API inputs to plain SI floats/arrays, with validation.

Every public function of the project accepts plain numbers in SI (m, m/s, kg,
J/kg, s; angles in degrees) or astropy Quantities of any compatible unit.
astropy is imported only when a Quantity or a string with a unit is actually passed, so that
``fits`` imports fast. The conversion and the range checks are the settings layer's
(:mod:`breakups.settings`).
"""
from __future__ import annotations

from breakups.settings import check_values, quantity


def to_si(value, unit: str, name: str):
    """Return ``value`` as a float64 scalar or array in ``unit`` (an astropy unit string).

    Quantities and strings with a unit ("10 km") are converted; plain numbers are taken to be in
    ``unit`` already (:func:`breakups.settings.quantity`). Raises ValueError naming ``name`` if
    the unit is incompatible.
    """
    return quantity(value, unit, name)


def positive(value, unit: str, name: str):
    """:func:`to_si`, then require every element finite and > 0."""
    return check_values(value, name, unit, 0.0, low_open=True)


def in_range(value, unit: str, name: str, low: float, high: float, *, include_high: bool = True):
    """:func:`to_si`, then require every element finite and in [low, high] (or [low, high))."""
    return check_values(value, name, unit, low, high, high_open=not include_high)
