"""Size-frequency distributions: cumulative N(>=D), readers of cumulative tables, and the
fits of Eq. (15) (one power law) and Eqs. (16)-(17) (two slopes) of Sevecek et al. (2017).

Diameters are in metres everywhere in the API; the fitted laws use D in km inside the
logarithm, as in the paper (``log N(>D) = q log[D]_km + c``, decimal logarithms).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from breakups.tables import data_lines
from fits.units import positive, to_si


@dataclass(frozen=True)
class CumulativeSFD:
    """A cumulative size-frequency distribution: ``number[i]`` bodies have D >= ``diameter[i]``.

    ``diameter`` [m] is non-increasing, ``number`` non-decreasing and > 0.
    """

    diameter: np.ndarray
    number: np.ndarray
    source: str = ""

    def __post_init__(self):
        d = np.asarray(to_si(self.diameter, "m", "diameter"), dtype=np.float64)
        n = np.asarray(self.number, dtype=np.float64)
        if d.ndim != 1 or d.shape != n.shape:
            raise ValueError(f"diameter and number must be 1-D arrays of one length, got {d.shape} and {n.shape}")
        if d.size == 0:
            raise ValueError("a cumulative SFD must have at least one row")
        if not (np.all(np.isfinite(d)) and np.all(d > 0)):
            raise ValueError("diameter must be finite and > 0 m")
        if not (np.all(np.isfinite(n)) and np.all(n > 0)):
            raise ValueError("number N(>=D) must be finite and > 0")
        if np.any(np.diff(d) > 0) or np.any(np.diff(n) < 0):
            raise ValueError("a cumulative SFD must have non-increasing diameter and non-decreasing N(>=D)")
        object.__setattr__(self, "diameter", d)
        object.__setattr__(self, "number", n)

    def __len__(self) -> int:
        return self.diameter.size

    def scaled(self, factor: float) -> "CumulativeSFD":
        """The same SFD with every diameter multiplied by ``factor`` (linear SFD scaling)."""
        return CumulativeSFD(self.diameter * float(factor), self.number.copy(), self.source)

    def above(self, d_min: float) -> "CumulativeSFD":
        """The rows with D >= ``d_min`` [m]."""
        keep = self.diameter >= d_min
        if not np.any(keep):
            raise ValueError(f"no body with D >= {d_min:g} m (largest is {self.diameter[0]:g} m)")
        return CumulativeSFD(self.diameter[keep], self.number[keep], self.source)


def cumulative(diameters) -> CumulativeSFD:
    """Cumulative SFD of a list of bodies: diameters [m] sorted down and N(>=D) at each.

    Bodies of equal diameter all get the count that includes every one of them.
    """
    d = np.sort(np.atleast_1d(positive(diameters, "m", "diameters")))[::-1]
    n = np.searchsorted(-d, -d, side="right").astype(np.float64)
    return CumulativeSFD(d, n)


def read_cumulative_sfd(path, *, log10: bool = False, unit: float = 1e3, strict: bool = False) -> CumulativeSFD:
    """Read a two-column cumulative SFD table: D, N(>=D), one body per row.

    Formats covered: the Boulder code's ``.hc`` files (D [km], N(>=D)), the Durda et al.
    (2007) ``.sfd`` library (D [km], N(>D), first row the largest remnant) and, with
    ``log10=True``, the Bottke et al. (2005/2015) table (log10 D [km], log10 N(>D)).
    Lines starting with ``#`` or ``/*`` are comments; rows with N = 0 or D = 0 (the ``.hc``
    files open with ``D 0`` and close with ``0 N_total``) are dropped; a negative or non-finite value
    is a ValueError naming its line. ``unit`` is the length of
    one table unit in metres. Rows are sorted by decreasing D and N is made non-decreasing
    (a running maximum): the digitised Durda et al. tables have small inversions (59 of the
    150 files), which this silently smooths. With ``strict=True`` the table must already be
    ordered (D non-increasing and N non-decreasing down the file) and a ValueError names the
    first row that is not.
    """
    path = Path(path)
    rows, linenos = [], []
    for lineno, text in data_lines(path):
        parts = text.split()
        try:
            rows.append((float(parts[0]), float(parts[1])))
        except (IndexError, ValueError) as exc:
            raise ValueError(f"{path}:{lineno}: expected two numbers 'D N', got {text!r}") from exc
        linenos.append(lineno)
    if not rows:
        raise ValueError(f"{path}: no data rows")
    table = np.array(rows)
    d, n = (10.0 ** table[:, 0], 10.0 ** table[:, 1]) if log10 else (table[:, 0], table[:, 1])
    bad = np.flatnonzero(~(np.isfinite(d) & np.isfinite(n) & (d >= 0) & (n >= 0)))
    if bad.size:
        i = bad[0]
        raise ValueError(f"{path}:{linenos[i]}: D and N(>=D) must be finite and >= 0 (rows with D = 0 or N = 0 are "
                         f"skipped), got D = {table[i, 0]:g}, N = {table[i, 1]:g}")
    keep = (n > 0) & (d > 0)
    if strict:
        dk, nk = d[keep], n[keep]
        bad = np.flatnonzero((np.diff(dk) > 0) | (np.diff(nk) < 0))
        if bad.size:
            i = bad[0]
            raise ValueError(f"{path}:{np.asarray(linenos)[keep][i + 1]}: not a cumulative SFD: D must not increase "
                             f"and N(>=D) must not decrease down the table (previous row D={dk[i]:g}, N={nk[i]:g}; "
                             f"this row D={dk[i + 1]:g}, N={nk[i + 1]:g}); pass strict=False to sort it")
    order = np.argsort(-d[keep], kind="stable")
    return CumulativeSFD(d[keep][order] * unit, np.maximum.accumulate(n[keep][order]), source=str(path))


# ---------------------------------------------------------------------------------------------
# Fits of Eq. (15) and Eqs. (16)-(17). Decimal logarithms of D in km and of N, as in the paper.

@dataclass(frozen=True)
class PowerLawFit:
    """Result of the Eq. (15) fit, log10 N(>D) = q log10[D]_km + c, with 1-sigma errors."""

    q: float
    c: float
    q_err: float
    c_err: float
    d_min: float
    d_max: float
    n_points: int
    rms: float

    def __call__(self, D):
        """N(>D) of the fitted law at D [m]."""
        return 10.0 ** (self.q * np.log10(positive(D, "m", "D") / 1e3) + self.c)


@dataclass(frozen=True)
class TwoSlopeFit:
    """Result of the Eqs. (16)-(17) fit with k fixed: limit slopes q1 (large D), q2 (small D),
    bend diameter D0 [m] and constant c, with 1-sigma errors (D0's from that of log10 D0)."""

    q1: float
    q2: float
    D0: float
    c: float
    q1_err: float
    q2_err: float
    D0_err: float
    c_err: float
    k: float
    n_points: int
    rms: float

    def __call__(self, D):
        """N(>D) of the fitted law at D [m]."""
        x = np.log10(positive(D, "m", "D") / 1e3) - np.log10(self.D0 / 1e3)
        return 10.0 ** (two_slope_K(x, self.q1, self.q2, self.k) + self.c)


def two_slope_K(x, q1, q2, k=10.0):
    """K(x) of Eq. (17): (q1 + q2) x / 2 + (q1 - q2) / (2k) ln(2 cosh kx).

    The logarithm is natural, which makes q1 and q2 the slopes for x -> +inf and -inf;
    ln(2 cosh kx) is evaluated as logaddexp(kx, -kx) so it never overflows.
    """
    x = np.asarray(x, float)
    return 0.5 * (q1 + q2) * x + 0.5 * (q1 - q2) / k * np.logaddexp(k * x, -k * x)


def _window(sfd: CumulativeSFD, d_min, d_max, need: int):
    if not isinstance(sfd, CumulativeSFD):
        sfd = cumulative(sfd)
    lo = sfd.diameter[-1] if d_min is None else positive(d_min, "m", "d_min")
    hi = sfd.diameter[0] if d_max is None else positive(d_max, "m", "d_max")
    if lo >= hi and not (d_min is None and d_max is None):
        raise ValueError(f"d_min must be < d_max, got {lo:g} m and {hi:g} m")
    keep = (sfd.diameter >= lo) & (sfd.diameter <= hi)
    if np.count_nonzero(keep) < need:
        raise ValueError(f"the window [{lo:g}, {hi:g}] m holds {np.count_nonzero(keep)} points, "
                         f"the fit needs at least {need}")
    return np.log10(sfd.diameter[keep] / 1e3), np.log10(sfd.number[keep]), float(lo), float(hi)


def fit_power_law(sfd, d_min=None, d_max=None) -> PowerLawFit:
    """Least-squares fit of Eq. (15) to a cumulative SFD (or a list of diameters [m]) over
    the diameter window [d_min, d_max] [m] (default: all of it), via scipy.optimize.curve_fit.

    Errors are the 1-sigma parameter errors scaled by the residual scatter.
    """
    from scipy.optimize import curve_fit

    x, y, lo, hi = _window(sfd, d_min, d_max, need=3)
    p0 = np.polyfit(x, y, 1)
    popt, pcov = curve_fit(lambda t, q, c: q * t + c, x, y, p0=p0)
    err = np.sqrt(np.diag(pcov))
    rms = float(np.sqrt(np.mean((popt[0] * x + popt[1] - y) ** 2)))
    return PowerLawFit(float(popt[0]), float(popt[1]), float(err[0]), float(err[1]), lo, hi, x.size, rms)


def _slope(x, y, default=-2.0):
    """Straight-line slope of y(x), or ``default`` with fewer than 3 distinct x."""
    if np.unique(x).size < 3:
        return default
    return float(np.polyfit(x, y, 1)[0])


def fit_two_slope(sfd, d_min=None, d_max=None, k: float = 10.0) -> TwoSlopeFit:
    """Least-squares fit of Eqs. (16)-(17) with k fixed (10, as in the paper): q1, q2, D0, c.

    The fit is non-linear and has local minima in D0, so it is started from a grid of bend
    positions across the window (slopes from straight-line fits either side) and the best
    converged solution is kept. Raises RuntimeError if no start converges.
    """
    from scipy.optimize import OptimizeWarning, curve_fit

    x, y, lo, hi = _window(sfd, d_min, d_max, need=5)

    def model(t, q1, q2, logd0, c):
        return two_slope_K(t - logd0, q1, q2, k) + c

    best = None
    order = np.argsort(x)
    xs, ys = x[order], y[order]
    for logd0 in np.quantile(xs, np.linspace(0.2, 0.8, 7)):
        big, small = xs >= logd0, xs <= logd0
        q1 = _slope(xs[big], ys[big])
        q2 = _slope(xs[small], ys[small])
        c0 = np.interp(logd0, xs, ys) - 0.5 * (q1 - q2) / k * np.log(2.0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OptimizeWarning)
            try:
                popt, pcov = curve_fit(model, x, y, p0=[q1, q2, logd0, c0], maxfev=20000)
            except RuntimeError:
                continue
        if not np.all(np.isfinite(pcov)):
            continue
        rss = float(np.sum((model(x, *popt) - y) ** 2))
        if best is None or rss < best[0]:
            best = (rss, popt, pcov)
    if best is None:
        raise RuntimeError("the two-slope fit (Eqs. 16-17) did not converge from any starting bend diameter")
    rss, popt, pcov = best
    err = np.sqrt(np.diag(pcov))
    d0 = 1e3 * 10.0 ** popt[2]
    return TwoSlopeFit(float(popt[0]), float(popt[1]), float(d0), float(popt[3]),
                       float(err[0]), float(err[1]), float(d0 * np.log(10.0) * err[2]), float(err[3]),
                       float(k), x.size, float(np.sqrt(rss / x.size)))
