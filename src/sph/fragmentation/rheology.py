r"""Rheology of the fragmentation phase: von Mises or Drucker-Prager yielding, damaged stress,
Hooke's law.

Storage convention: a symmetric 3x3 tensor (the deviatoric stress S, the total stress
sigma, the strain rate) is stored as 6 components in the order

    [xx, yy, zz, xy, xz, yz]

(index constants ``XX, YY, ZZ, XY, XZ, YZ``). S is traceless; its zz component is kept
explicitly (zz = -(xx + yy) up to round-off), the functions here do not re-derive it.
Double contractions count the off-diagonal components twice:
S:S = S_xx^2 + S_yy^2 + S_zz^2 + 2 (S_xy^2 + S_xz^2 + S_yz^2).

All kernels are ``@njit(cache=True)`` scalar functions for the solver's ``prange`` loops;
they return tuples of floats and allocate nothing.
"""
from __future__ import annotations

import math

from numba import njit

XX, YY, ZZ, XY, XZ, YZ = 0, 1, 2, 3, 4, 5


@njit(cache=True, fastmath=False)
def double_dot(a_xx, a_yy, a_zz, a_xy, a_xz, a_yz, b_xx, b_yy, b_zz, b_xy, b_xz, b_yz):
    """A:B of two symmetric tensors in the 6-component layout (off-diagonals counted twice)."""
    return (a_xx * b_xx + a_yy * b_yy + a_zz * b_zz
            + 2.0 * (a_xy * b_xy + a_xz * b_xz + a_yz * b_yz))


@njit(cache=True, fastmath=False)
def yield_stress(Y0, u, u_melt, soften):
    """Y = Y0, or with ``soften`` Y = Y0 max(1 - u/u_melt, 0) (thermal softening towards melt).

    The linear softening is that of Jutzi et al. (2015, Asteroids IV, Sec. 3.2, after
    Collins et al. 2004) and of OpenSPH's von Mises rheology; u < 0 gives Y = Y0.
    """
    if not soften:
        return Y0
    if u <= 0.0:
        return Y0
    x = 1.0 - u / u_melt
    return Y0 * x if x > 0.0 else 0.0


@njit(cache=True, fastmath=False)
def von_mises_factor(s_xx, s_yy, s_zz, s_xy, s_xz, s_yz, Y0, u, u_melt, soften, radial_return=False):
    r"""Von Mises reduction factor f of the deviatoric stress (S -> f S).

    Default (``radial_return=False``), the paper's factor (Sevecek et al. 2017, Sec. 2.1;
    Benz & Asphaug 1994, Icarus 107, 98, after Wilkins 1964)::

        f = min[ Y^2 / (3/2 S:S), 1 ]   ( = min[Y^2 / (3 J2), 1],  J2 = S:S / 2 )

    With ``radial_return=True`` the radial return onto the yield surface,
    f = min[ Y / sqrt(3/2 S:S), 1 ], after which sqrt(3/2 (fS):(fS)) = Y exactly.
    (The paper's f leaves a stress above yield at sqrt(3 J2') = Y^2 / sqrt(3 J2) < Y,
    i.e. inside the surface: for an overshoot sqrt(3 J2) = Y (1 + e) it returns to about
    Y (1 - 2 e), removing twice the overshoot, where radial return lands on Y exactly.)

    Y = :func:`yield_stress` (Y0, softened towards ``u_melt`` if ``soften``). f = 1 for
    S = 0; f = 0 when Y = 0 (molten) and S != 0.
    """
    ss = double_dot(s_xx, s_yy, s_zz, s_xy, s_xz, s_yz, s_xx, s_yy, s_zz, s_xy, s_xz, s_yz)
    j = 1.5 * ss  # = 3 J2 = von Mises stress squared
    Y = yield_stress(Y0, u, u_melt, soften)
    if j <= Y * Y:
        return 1.0
    if radial_return:
        return Y / math.sqrt(j)
    return Y * Y / j


@njit(cache=True, fastmath=False)
def drucker_prager_yield(P, D, Yc, YM, mu_i, mu_d):
    r"""Pressure-dependent shear strength of intact and damaged rock (Collins et al. 2004,
    MAPS 39, 217; Jutzi et al. 2015, Asteroids IV, Sec. 3.2)::

        Y_i = Yc + mu_i P / (1 + mu_i P+ / (YM - Yc))      intact (Lundborg), P+ = max(P, 0)
        Y_d = mu_d P                                        fully damaged (dry friction)
        Y   = Y_i                  if Y_d > Y_i
              (1 - D) Y_i + D Y_d  otherwise

    clipped at Y >= 0. P is the damaged pressure (1 - D H(-P)) P: a broken rock has no
    tension and, in tension or at P = 0, no shear strength; under compression it keeps
    mu_d P. Y is the limit of sqrt(J2) (J2 = S:S / 2, :func:`drucker_prager_factor`), as in
    Collins et al.; Yc the cohesion, YM the von Mises limit at high pressure.
    """
    if D < 0.0:
        D = 0.0
    elif D > 1.0:
        D = 1.0
    p = P * (1.0 - D) if P < 0.0 else P
    Yi = Yc + mu_i * p / (1.0 + mu_i * max(p, 0.0) / (YM - Yc))
    Yd = mu_d * p
    Y = Yi if Yd > Yi else (1.0 - D) * Yi + D * Yd
    return Y if Y > 0.0 else 0.0


@njit(cache=True, fastmath=False)
def drucker_prager_factor(s_xx, s_yy, s_zz, s_xy, s_xz, s_yz, Y):
    r"""Radial return onto sqrt(J2) <= Y: f = min(Y / sqrt(J2), 1), J2 = S:S / 2 (S -> f S).

    f = 1 for S = 0 and f = 0 when Y = 0 and S != 0. Y from :func:`drucker_prager_yield`
    (optionally softened towards melt by :func:`yield_stress`).
    """
    ss = double_dot(s_xx, s_yy, s_zz, s_xy, s_xz, s_yz, s_xx, s_yy, s_zz, s_xy, s_xz, s_yz)
    j2 = 0.5 * ss
    if j2 <= Y * Y:
        return 1.0
    return Y / math.sqrt(j2)


@njit(cache=True, fastmath=False)
def damaged_stress(P, s_xx, s_yy, s_zz, s_xy, s_xz, s_yz, f, D):
    r"""Total stress of damaged, yielded material (Sevecek et al. 2017, Sec. 2.1)::

        sigma = -(1 - D H(-P)) P 1 + (1 - D) f S

    H the Heaviside step: damage removes tension (P < 0) but never compression, and
    scales the (yield-limited, factor f) deviatoric stress S by (1 - D) in both signs.
    Returns (sig_xx, sig_yy, sig_zz, sig_xy, sig_xz, sig_yz). D is the damage itself
    (not D^(1/3)), clipped here to [0, 1]; a floor on 1 - D (Appendix C) is applied
    to D in :mod:`sph.fragmentation.damage`.
    """
    if D < 0.0:
        D = 0.0
    elif D > 1.0:
        D = 1.0
    p_eff = P * (1.0 - D) if P < 0.0 else P
    g = (1.0 - D) * f
    return (g * s_xx - p_eff, g * s_yy - p_eff, g * s_zz - p_eff,
            g * s_xy, g * s_xz, g * s_yz)


@njit(cache=True, fastmath=False)
def yield_limited_stress(P, s_xx, s_yy, s_zz, s_xy, s_xz, s_yz, D):
    r"""Total stress when damage acts through the yield stress (OpenSPH's von Mises rheology)::

        sigma = -(1 - D H(-P)) P 1 + S

    S has already been returned onto the damaged yield surface sqrt(3 J2) <= (1 - D) Y
    (``von_mises_factor`` with Y0 (1 - D)), so damage weakens the material's strength but
    not its elastic stiffness, and a fully damaged particle carries no deviatoric stress.
    """
    if D < 0.0:
        D = 0.0
    elif D > 1.0:
        D = 1.0
    p_eff = P * (1.0 - D) if P < 0.0 else P
    return (s_xx - p_eff, s_yy - p_eff, s_zz - p_eff, s_xy, s_xz, s_yz)


@njit(cache=True, fastmath=False)
def deviatoric_stress_rate(s_xx, s_yy, s_zz, s_xy, s_xz, s_yz,
                           e_xx, e_yy, e_zz, e_xy, e_xz, e_yz,
                           r_xy, r_xz, r_yz, mu, rotation):
    r"""dS/dt of Hooke's law, Eq. (4)/(8) of the paper, with optional Jaumann terms::

        dS/dt = 2 mu (eps_dot - 1/3 tr(eps_dot) 1) [+ R S - S R]

    eps_dot = strain rate (e_* components, 6-layout), R the rotation-rate tensor,
    R_ab = 1/2 (dv_a/dx_b - dv_b/dx_a), given by its components r_xy, r_xz, r_yz
    (R_yx = -r_xy, ...). With ``rotation`` the objective (Jaumann) terms R S - S R are
    added (= S^{ag} R^{bg} + S^{bg} R^{ag} of Libersky & Petschek 1991 / Benz & Asphaug
    1994): a stress carried by a rigidly rotating body then rotates with it instead of
    staying fixed in space. The paper's Eq. (4) omits them. Returns 6 components
    (traceless by construction).
    """
    tr3 = (e_xx + e_yy + e_zz) / 3.0
    two_mu = 2.0 * mu
    d_xx = two_mu * (e_xx - tr3)
    d_yy = two_mu * (e_yy - tr3)
    d_zz = two_mu * (e_zz - tr3)
    d_xy = two_mu * e_xy
    d_xz = two_mu * e_xz
    d_yz = two_mu * e_yz
    if rotation:
        # C = R S - S R = R S + (R S)^T for antisymmetric R and symmetric S
        # R = [[0, rxy, rxz], [-rxy, 0, ryz], [-rxz, -ryz, 0]]
        rs_xx = r_xy * s_xy + r_xz * s_xz
        rs_yy = -r_xy * s_xy + r_yz * s_yz
        rs_zz = -r_xz * s_xz - r_yz * s_yz
        rs_xy = r_xy * s_yy + r_xz * s_yz          # (RS)_xy
        rs_yx = -r_xy * s_xx + r_yz * s_xz         # (RS)_yx
        rs_xz = r_xy * s_yz + r_xz * s_zz          # (RS)_xz
        rs_zx = -r_xz * s_xx - r_yz * s_xy         # (RS)_zx
        rs_yz = -r_xy * s_xz + r_yz * s_zz         # (RS)_yz
        rs_zy = -r_xz * s_xy - r_yz * s_yy         # (RS)_zy
        d_xx += 2.0 * rs_xx
        d_yy += 2.0 * rs_yy
        d_zz += 2.0 * rs_zz
        d_xy += rs_xy + rs_yx
        d_xz += rs_xz + rs_zx
        d_yz += rs_yz + rs_zy
    return d_xx, d_yy, d_zz, d_xy, d_xz, d_yz
