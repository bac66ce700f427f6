r"""Monaghan's artificial stress against the tensile instability (Monaghan 2000, J. Comput. Phys.
159, 290; Gray, Monaghan & Swift 2001, Comput. Methods Appl. Mech. Eng. 190, 6641).

Under tension, SPH particles clump into pairs: with the M4 kernel a neighbour beyond the inflection
of W (q > 2/3, where our lattice neighbours sit) is pulled closer by a tensile stress. The remedy
adds, between every pair, a short-range repulsion that acts only where a principal stress is
tensile:

    dv_i/dt += sum_j m_j f_ij^n (R_i + R_j) . grad_i W_ij,    f_ij = W(r_ij, h_ij) / W(dp_ij, h_ij),

with R_i, in the principal frame of the total stress sigma_i (tension > 0), R^aa = -epsilon
sigma^aa / rho_i^2 where sigma^aa > 0 and 0 elsewhere, turned back to the lab frame; n = 4
(:data:`EXPONENT`); dp_ij the mean of the two particles' lattice spacings (sqrt(2) m / rho)^(1/3)
(the HCP spacing of the particle's volume, so f = 1 at a lattice neighbour). The energy equation
gets the matching du_i/dt -= 1/2 sum_j m_j (v_i - v_j) . f_ij^n (R_i + R_j) . grad_i W_ij, which
keeps the total energy conserved. ``Numerics.artificial_stress`` is epsilon (0: off, the paper's
scheme; Gray et al. use 0.3); docs/performance.md ("tensile instability") gives the measurements.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from sph.fragmentation.equations import PAIR_FASTMATH
from sph.fragmentation.kernels import grad_factor, kernel

#: n of f_ij^n (Gray et al. 2001).
EXPONENT = 4


@njit(parallel=True, cache=True)
def stress_tensor(sigma, rho, epsilon, R):
    """R (N, 6; xx, yy, zz, xy, xz, yz) of the module docstring from the total stress sigma."""
    for i in prange(sigma.shape[0]):
        s = sigma[i]
        A = np.empty((3, 3))
        A[0, 0], A[1, 1], A[2, 2] = s[0], s[1], s[2]
        A[0, 1] = A[1, 0] = s[3]
        A[0, 2] = A[2, 0] = s[4]
        A[1, 2] = A[2, 1] = s[5]
        w, Q = np.linalg.eigh(A)
        scale = -epsilon / (rho[i] * rho[i])
        r = np.zeros(3)
        for k in range(3):
            if w[k] > 0.0:
                r[k] = scale * w[k]
        R[i, 0] = r[0] * Q[0, 0] * Q[0, 0] + r[1] * Q[0, 1] * Q[0, 1] + r[2] * Q[0, 2] * Q[0, 2]
        R[i, 1] = r[0] * Q[1, 0] * Q[1, 0] + r[1] * Q[1, 1] * Q[1, 1] + r[2] * Q[1, 2] * Q[1, 2]
        R[i, 2] = r[0] * Q[2, 0] * Q[2, 0] + r[1] * Q[2, 1] * Q[2, 1] + r[2] * Q[2, 2] * Q[2, 2]
        R[i, 3] = r[0] * Q[0, 0] * Q[1, 0] + r[1] * Q[0, 1] * Q[1, 1] + r[2] * Q[0, 2] * Q[1, 2]
        R[i, 4] = r[0] * Q[0, 0] * Q[2, 0] + r[1] * Q[0, 1] * Q[2, 1] + r[2] * Q[0, 2] * Q[2, 2]
        R[i, 5] = r[0] * Q[1, 0] * Q[2, 0] + r[1] * Q[1, 1] * Q[2, 1] + r[2] * Q[1, 2] * Q[2, 2]


@njit(parallel=True, cache=True, fastmath=PAIR_FASTMATH, error_model="numpy")
def add_forces(x, v, m, rho, h, R, offsets, index, acc, du):
    """Add the artificial-stress acceleration and its heating (module docstring) to acc and du."""
    n = x.shape[0]
    dp = np.empty(n)
    for i in prange(n):
        dp[i] = (math.sqrt(2.0) * m[i] / rho[i]) ** (1.0 / 3.0)
    for i in prange(n):
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        heat = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = index[k]
            r0 = x[i, 0] - x[j, 0]
            r1 = x[i, 1] - x[j, 1]
            r2 = x[i, 2] - x[j, 2]
            r = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
            hij = 0.5 * (h[i] + h[j])
            wd = kernel(0.5 * (dp[i] + dp[j]), hij)
            if wd <= 0.0:
                continue
            fn = (kernel(r, hij) / wd) ** EXPONENT
            if fn == 0.0:
                continue
            g = grad_factor(r, hij) * m[j] * fn
            w0 = g * r0
            w1 = g * r1
            w2 = g * r2
            t0 = R[i, 0] + R[j, 0]
            t1 = R[i, 1] + R[j, 1]
            t2 = R[i, 2] + R[j, 2]
            t3 = R[i, 3] + R[j, 3]
            t4 = R[i, 4] + R[j, 4]
            t5 = R[i, 5] + R[j, 5]
            b0 = t0 * w0 + t3 * w1 + t4 * w2
            b1 = t3 * w0 + t1 * w1 + t5 * w2
            b2 = t4 * w0 + t5 * w1 + t2 * w2
            a0 += b0
            a1 += b1
            a2 += b2
            heat -= 0.5 * ((v[i, 0] - v[j, 0]) * b0 + (v[i, 1] - v[j, 1]) * b1 + (v[i, 2] - v[j, 2]) * b2)
        acc[i, 0] += a0
        acc[i, 1] += a1
        acc[i, 2] += a2
        du[i] += heat
