r"""Equations of state: Tillotson (1962) for solids, an ideal gas for hydro tests.

All kernels are ``@njit(cache=True)`` scalar float64 functions that the solver calls
from inside its ``prange`` loops; :func:`compute_pressure` is the vectorised
(``parallel=True``) loop over particles.

Tillotson EOS
-------------
Form and notation of Melosh (1989, *Impact Cratering*, App. II) and Benz & Asphaug
(1999, Icarus 142, 5, Eqs. 1-3), after Tillotson (1962, GA-3216). With
eta = rho / rho0, mu = eta - 1, z = rho0 / rho - 1 and
omega = 1 + u / (u0 eta^2):

* compressed (rho >= rho0) and cold expanded (rho < rho0, u <= u_iv) states::

      P_c = [a + b / omega] rho u + A mu + B mu^2

* expanded hot states (rho < rho0, u >= u_cv)::

      P_e = a rho u + [b rho u / omega + A mu exp(-beta z)] exp(-alpha z^2)

* hybrid states (rho < rho0, u_iv < u < u_cv), linear in u between the two::

      P = [(u - u_iv) P_e + (u_cv - u) P_c] / (u_cv - u_iv)

The cold expanded branch keeps the tension A mu + B mu^2 (an intact body carries it;
damage removes it in :func:`sph.fragmentation.rheology.damaged_stress`).

Sound speed: the adiabatic c^2 = (dP/drho)_s = dP/drho|_u + (P / rho^2) dP/du|_rho,
with the derivatives of each branch taken analytically (and of the interpolation
formula, including its d/du of the weights, in the hybrid region). It is floored::

      c = sqrt(max(c^2, c_min^2)),   c_min = mat[CS_MIN] = f_floor sqrt(A / rho0)

(f_floor = ``Material.cs_floor_fraction``, default 0.25, i.e. 786 m/s for basalt).
c^2 < 0 occurs in tension (P < 0) and in the expanded states; the floor keeps the
artificial viscosity and the Courant step meaningful there. The floor is our choice,
not a Tillotson constant.

Robustness: u < 0 is evaluated as u = 0 and rho < 0 as rho = 0; omega and the
exponentials are evaluated in forms that are finite at rho = 0 and for huge u (the
factor 1/omega is computed as q = u0 eta^2 / (u0 eta^2 + u), q = 1 at u = 0), so no
(rho >= 0, u >= 0) gives NaN. At rho = 0 the cold branch gives P = B - A (0 for basalt),
the expanded branch P = 0.
"""
from __future__ import annotations

import math

from numba import njit, prange

from sph.fragmentation.materials import (CS_MIN, RHO0, TIL_A, TIL_ALPHA, TIL_B, TIL_BETA, TIL_a, TIL_b,
                        U0, U_CV, U_IV)

# exp(-x) underflows to 0 for x > ~745; beyond this the expanded-state terms vanish.
_EXP_CUTOFF = 700.0


@njit(cache=True, fastmath=False)
def _inv_omega(u, eta, u0):
    """q = 1/omega = u0 eta^2 / (u0 eta^2 + u), finite for eta = 0 or u = 0 (q = 1 at u = 0)."""
    x0 = u0 * eta * eta
    den = x0 + u
    if den <= 0.0:
        return 1.0
    return x0 / den


@njit(cache=True, fastmath=False)
def _compressed(rho, u, mat):
    """(P_c, dP_c/drho, (dP_c/du)/rho) of the compressed / cold-expanded form."""
    rho0 = mat[RHO0]
    A = mat[TIL_A]
    B = mat[TIL_B]
    a = mat[TIL_a]
    b = mat[TIL_b]
    eta = rho / rho0
    mu = eta - 1.0
    q = _inv_omega(u, eta, mat[U0])
    P = (a + b * q) * rho * u + A * mu + B * mu * mu
    # d(1/omega)/drho = 2 q (1 - q) / rho, hence rho u d(1/omega)/drho = 2 u q (1 - q)
    dPdrho = (a + b * q) * u + 2.0 * b * u * q * (1.0 - q) + (A + 2.0 * B * mu) / rho0
    # d(u/omega)/du = q^2
    dPdu_rho = a + b * q * q
    return P, dPdrho, dPdu_rho


@njit(cache=True, fastmath=False)
def _expanded(rho, u, mat):
    """(P_e, dP_e/drho, (dP_e/du)/rho) of the expanded hot form (rho < rho0 expected)."""
    a = mat[TIL_a]
    if rho <= 0.0:
        return 0.0, a * u, a
    rho0 = mat[RHO0]
    A = mat[TIL_A]
    b = mat[TIL_b]
    alpha = mat[TIL_ALPHA]
    beta = mat[TIL_BETA]
    eta = rho / rho0
    mu = eta - 1.0
    z = rho0 / rho - 1.0
    az2 = alpha * z * z
    P = a * rho * u
    dPdrho = a * u
    dPdu_rho = a
    if az2 < _EXP_CUTOFF:
        q = _inv_omega(u, eta, mat[U0])
        e2 = math.exp(-az2)
        e1 = math.exp(-beta * z) if beta * z < _EXP_CUTOFF else 0.0
        inner = b * rho * u * q + A * mu * e1
        dz = rho0 / (rho * rho)  # -dz/drho
        d_inner = b * u * q + 2.0 * b * u * q * (1.0 - q) + A * e1 / rho0 + A * mu * e1 * beta * dz
        P += inner * e2
        dPdrho += e2 * d_inner + inner * e2 * 2.0 * alpha * z * dz
        dPdu_rho += e2 * b * q * q
    return P, dPdrho, dPdu_rho


@njit(cache=True, fastmath=False)
def tillotson(rho, u, mat):
    r"""Tillotson pressure and sound speed: ``(P [Pa], cs [m/s])`` at (rho [kg/m^3], u [J/kg]).

    ``mat`` is :meth:`sph.fragmentation.materials.Material.as_array`. Branches (module docstring):
    compressed / cold expanded if rho >= rho0 or u <= u_iv, expanded if u >= u_cv,
    else the linear interpolation in u. cs = sqrt(max(dP/drho|_u + P/rho^2 dP/du|_rho,
    mat[CS_MIN]^2)). Finite for every rho >= 0, u >= 0 up to rho ~ 1e150 kg/m^3 (where eta^2 overflows).
    """
    if rho < 0.0:
        rho = 0.0
    if u < 0.0:
        u = 0.0
    rho0 = mat[RHO0]
    u_iv = mat[U_IV]
    u_cv = mat[U_CV]
    cmin = mat[CS_MIN]
    if rho >= rho0 or u <= u_iv:
        P, dPdrho, g = _compressed(rho, u, mat)
        c2 = dPdrho
        if rho > 0.0:
            c2 += P / rho * g
    elif u >= u_cv:
        P, dPdrho, g = _expanded(rho, u, mat)
        c2 = dPdrho
        if rho > 0.0:
            c2 += P / rho * g
        else:  # limit rho -> 0: P / rho -> a u, g -> a
            c2 += mat[TIL_a] * mat[TIL_a] * u
    else:
        Pc, dc, gc = _compressed(rho, u, mat)
        Pe, de, ge = _expanded(rho, u, mat)
        du = u_cv - u_iv
        w = (u - u_iv) / du
        P = w * Pe + (1.0 - w) * Pc
        c2 = w * de + (1.0 - w) * dc
        if rho > 0.0:
            # (P / rho^2) dP/du with dP/du = rho (w ge + (1 - w) gc) + (Pe - Pc) / du
            c2 += P / rho * (w * ge + (1.0 - w) * gc) + (P / rho) * ((Pe - Pc) / du) / rho
    if not (c2 > cmin * cmin):  # also catches NaN
        c2 = cmin * cmin
    return P, math.sqrt(c2)


@njit(cache=True, fastmath=False)
def ideal_gas(rho, u, gamma):
    """Ideal gas ``(P, cs)``: P = (gamma - 1) rho u, cs = sqrt(gamma (gamma - 1) u).

    For the hydro tests (Sedov-Taylor, Sod). u < 0 and rho < 0 are evaluated as 0
    (cs = 0 at u = 0, physically correct; the solver's signal speed must allow it).
    """
    if rho < 0.0:
        rho = 0.0
    if u < 0.0:
        u = 0.0
    return (gamma - 1.0) * rho * u, math.sqrt(gamma * (gamma - 1.0) * u)


@njit(parallel=True, cache=True, fastmath=False)
def compute_pressure(rho, u, mat, P_out, cs_out):
    """Tillotson P and cs of every particle into ``P_out``, ``cs_out`` (float64 arrays, len N)."""
    for i in prange(rho.shape[0]):
        P, cs = tillotson(rho[i], u[i], mat)
        P_out[i] = P
        cs_out[i] = cs
