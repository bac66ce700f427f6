r"""The M4 cubic-spline kernel in 3D (Monaghan & Lattanzio 1985) and its gradient.

With q = r / h and support radius 2h::

    W(r, h) = 1 / (pi h^3) * { 1 - 3/2 q^2 + 3/4 q^3     0 <= q < 1
                             { 1/4 (2 - q)^3             1 <= q < 2
                             { 0                         q >= 2

normalised so that the integral of W over space is 1. The solver uses the
symmetrised smoothing length h_ij = (h_i + h_j) / 2 of the paper (below Eq. 9), so
W_ij = W_ji and grad_i W_ij = -grad_j W_ij, which makes the momentum equation
(6) conserve linear momentum exactly.

:func:`grad_factor` returns F = (dW/dr) / r so that grad_i W_ij = F (r_i - r_j):
the pair loops multiply it by the separation vector they already hold.
"""
from __future__ import annotations

import math

from numba import njit

#: Support radius in units of h: W(r, h) = 0 for r >= SUPPORT * h.
SUPPORT = 2.0

_NORM = 1.0 / math.pi


@njit(cache=True, inline="always")
def kernel(r, h):
    """W(r, h) [m^-3] of the M4 cubic spline (support 2h)."""
    q = r / h
    s = _NORM / (h * h * h)
    if q < 1.0:
        return s * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
    if q < 2.0:
        t = 2.0 - q
        return s * 0.25 * t * t * t
    return 0.0


@njit(cache=True, inline="always")
def kernel_derivative(r, h):
    """dW/dr (r, h) [m^-4] of the M4 cubic spline (<= 0)."""
    q = r / h
    s = _NORM / (h * h * h * h)
    if q < 1.0:
        return s * (-3.0 * q + 2.25 * q * q)
    if q < 2.0:
        t = 2.0 - q
        return -s * 0.75 * t * t
    return 0.0


@njit(cache=True, inline="always")
def grad_factor(r, h):
    """F = (dW/dr) / r [m^-5], so that grad W = F * (r_i - r_j); finite at r = 0.

    Near r = 0, dW/dr / r -> -3 / (pi h^5) (its analytic limit), so coincident
    particles get a zero gradient without a division by zero.
    """
    q = r / h
    s = _NORM / (h * h * h * h * h)
    if q < 1.0:
        return s * (-3.0 + 2.25 * q)
    if q < 2.0:
        t = 2.0 - q
        return -s * 0.75 * t * t / q
    return 0.0
