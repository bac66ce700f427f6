"""Readable logarithmic axes for the project's figures.

Matplotlib's default log axis labels minor ticks as ``2×10^-1, 3×10^-1, ...`` when the view
spans about a decade, and those labels overlap. :func:`log_axes` puts the labels on major ticks
only, written as plain numbers (0.3, 1, 3) when the view lies between 1e-4 and 1e6 (else as
powers of ten), and picks the ticks from the span of the view when the figure is drawn: 1, 2, 5
per decade up to 1.3 decades, 1 and 3 per decade up to 3, powers of ten beyond (every n-th
decade above 8). Minor ticks stay unlabelled.
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib import ticker

#: A log axis whose view lies within these bounds is labelled with plain numbers, else with powers of ten.
PLAIN_RANGE = (1e-4, 1e6)


def tick_label(value: float, plain: bool = True) -> str:
    """``value`` as a plain number (0.3, 1, 3000) or, with ``plain`` false, as 10^k or a x 10^k."""
    if plain or value <= 0 or not math.isfinite(value):
        return f"{value:.6g}"
    exponent = math.floor(math.log10(value) + 1e-9)
    mantissa = value / 10.0 ** exponent
    head = "" if math.isclose(mantissa, 1.0) else f"{mantissa:.3g}\\times"
    return f"${head}10^{{{exponent}}}$"


class LogLabels(ticker.Formatter):
    """Labels of :class:`LogTicks`: plain numbers when the view lies within :data:`PLAIN_RANGE`."""

    def __call__(self, x, pos=None):
        lo, hi = sorted(self.axis.get_view_interval()) if self.axis is not None else (x, x)
        return tick_label(x, PLAIN_RANGE[0] <= lo and hi < PLAIN_RANGE[1])


class LogTicks(ticker.Locator):
    """Major ticks of a log axis chosen from the decades the view spans (module docstring)."""

    def __call__(self):
        return self.tick_values(*self.axis.get_view_interval())

    def tick_values(self, vmin, vmax):
        lo, hi = sorted((float(vmin), float(vmax)))
        if lo <= 0.0:
            lo = self.axis.get_minpos() if self.axis is not None else hi * 1e-3
        span = math.log10(hi / lo)
        subs, step = ((1, 2, 5), 1) if span <= 1.3 else ((1, 3), 1) if span <= 3 else ((1,), math.ceil(span / 8))
        first, last = math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1
        ticks = np.array([s * 10.0 ** e for e in range(first - first % step, last + 1, step) for s in subs])
        if np.count_nonzero((ticks >= lo) & (ticks <= hi)) < 2:  # a narrow view: linear ticks
            return ticker.MaxNLocator(4).tick_values(lo, hi)
        return ticks


def log_axes(ax, which: str = "xy") -> None:
    """Log-scale the axes of ``ax`` named in ``which`` ("x", "y" or "xy") with readable labels."""
    for name in which:
        axis = ax.xaxis if name == "x" else ax.yaxis
        (ax.set_xscale if name == "x" else ax.set_yscale)("log")
        axis.set_major_locator(LogTicks())
        axis.set_major_formatter(LogLabels())
        axis.set_minor_formatter(ticker.NullFormatter())
