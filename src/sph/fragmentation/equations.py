r"""The SPH equations of the fragmentation phase (Section 2.1 of the paper).

One pair loop over the CSR neighbour rows (:func:`pair_loop`), ``prange`` over
particles; every particle writes only its own row (no races, no atomics), so each
pair is visited twice (once from each side). Per evaluation:

1. :func:`particle_stress` (particle-local): EOS pressure and sound speed, the
   damaged total stress, and the signal speed used by the Courant criterion. With
   ``Physics.damaged_yield`` (default) sigma = -(1 - D H(-P)) P 1 + S, S returned onto the
   damaged yield surface (1 - D) Y by :func:`apply_yield`, the plastic return of each
   integration stage (``sph.fragmentation.rheology.yield_limited_stress``); otherwise the paper's
   sigma = -(1 - D H(-P)) P 1 + (1 - D) f S with the undamaged Y (``damaged_stress``).
   ``Physics.yield_criterion = "drucker_prager"`` replaces the von Mises surface by the
   pressure-dependent strength of Collins et al. (2004), damage entering through Y(P, D).
2. kinematics (in :func:`pair_loop`): the velocity gradient
   G_i = sum_j (m_j / rho_j) (v_j - v_i) (x) grad_i W_ij. From it:

   * continuity, Eq. (5): drho_i/dt = -rho_i tr G_i;
   * smoothing length: dh_i/dt = h_i tr(G_i) / 3 (so h ~ rho^(-1/3));
   * energy, Eq. (7): du_i/dt = sigma_i : G_i / rho_i (= -P/rho tr eps + S:eps/rho
     with the damaged P and S actually used in the momentum equation);
   * strain rate eps_i = sym(G_i C_i) and rotation rate R_i = antisym(G_i C_i),
     Eq. (9), C_i the inverse kernel moment matrix (``strain_rate_correction``, else
     C = 1), and Hooke's law, Eq. (8), dS/dt = 2 mu (eps - tr(eps)/3 1) [+ R S - S R]
     (``sph.fragmentation.rheology.deviatoric_stress_rate``, Jaumann terms behind ``rotation``).

   Eq. (9) of the paper weights the velocity differences by m_j / rho_i; we use
   the volume m_j / rho_j of Eq. (5) instead. The two agree for uniform density;
   ours makes tr G exactly the div v of the continuity equation and makes Eq. (7)
   the exact energy partner of Eq. (6) (sum_i m_i (v_i . dv_i/dt + du_i/dt) = 0 to
   round-off for any stress), which the paper's energy test needs.
3. forces (in the same :func:`pair_loop`): momentum, Eq. (6),
   dv_i/dt = sum_j m_j (sigma_i + sigma_j) / (rho_i rho_j) . grad_i W_ij, and the
   artificial viscosity of Eqs. (10)-(11) (Monaghan & Gingold 1983) in momentum,
   -sum_j m_j Pi_ij grad_i W_ij, and energy, +1/2 sum_j m_j Pi_ij (v_i - v_j) .
   grad_i W_ij, with c, rho the pair means and h the symmetrised length; it also
   records max_j |mu_ij| for the Courant criterion.
4. :func:`damage_derivative` (particle-local): d D^(1/3)/dt of Grady-Kipp fracture
   (``sph.fragmentation.damage``).

Gravity seam: no self-gravity in this phase (the paper neglects it for 10 km
targets). Additional accelerations enter after step 3: the integrator calls
``add_acceleration(x, m, h, acc)`` of each object in its ``accelerations`` list
(a gravity solver for larger targets would be one; see :mod:`sph.fragmentation.integrator`).
"""
from __future__ import annotations

import math

from numba import njit, prange

import sph.fragmentation.damage as dmg
from sph.fragmentation.eos import ideal_gas, tillotson
from sph.fragmentation.kernels import grad_factor
from sph.fragmentation.materials import COHESION, MU, MU_D, MU_I, U_MELT, Y0, YOUNG
from sph.fragmentation.rheology import (damaged_stress, deviatoric_stress_rate, drucker_prager_factor,
                       drucker_prager_yield, von_mises_factor, yield_limited_stress,
                       yield_stress)

#: EOS codes of :func:`particle_stress`.
EOS_TILLOTSON = 0
EOS_IDEAL_GAS = 1

#: Yield criteria of :func:`apply_yield` and :func:`shear_active` (``Physics.yield_criterion``).
YIELD_VON_MISES = 0
YIELD_DRUCKER_PRAGER = 1

#: Smallest determinant of the kernel moment matrix for which the strain-rate
#: correction is applied (1 for a full neighbourhood; below, C = 1 is used).
CORRECTION_MIN_DET = 1e-2

#: Stresses below this [Pa] count as zero in the tensile-strain test of damage_derivative.
TINY_STRESS = 1e-60

#: fastmath flags of the pair loops: reassociation/contraction let LLVM vectorise
#: the neighbour sums; no 'nnan'/'ninf', so NaN checks downstream stay valid.
PAIR_FASTMATH = {"reassoc", "contract", "nsz", "arcp"}


@njit(parallel=True, cache=True)
def particle_stress(rho, u, S, cbrt_D, mat, eos, gamma, strength, damage_yield, P, cs, sigma,
                    csig):
    """EOS (P, cs), damaged total stress sigma (N, 6) and signal speed csig per particle.

    ``damage_yield`` False: sigma = -(1 - D H(-P)) P 1 + (1 - D) S (damage scales the stress,
    ``sph.fragmentation.rheology.damaged_stress``); True: sigma = -(1 - D H(-P)) P 1 + S, S already limited
    by the damaged yield stress (1 - D) Y in :func:`apply_yield`
    (``sph.fragmentation.rheology.yield_limited_stress``).
    """
    mu = mat[MU]
    for i in prange(rho.shape[0]):
        if eos == EOS_IDEAL_GAS:
            p, c = ideal_gas(rho[i], u[i], gamma)
        else:
            p, c = tillotson(rho[i], u[i], mat)
        P[i] = p
        cs[i] = c
        if strength:
            d = cbrt_D[i] * cbrt_D[i] * cbrt_D[i]
            if damage_yield:
                s0, s1, s2, s3, s4, s5 = yield_limited_stress(p, S[i, 0], S[i, 1], S[i, 2],
                                                              S[i, 3], S[i, 4], S[i, 5], d)
            else:
                s0, s1, s2, s3, s4, s5 = damaged_stress(p, S[i, 0], S[i, 1], S[i, 2], S[i, 3],
                                                        S[i, 4], S[i, 5], 1.0, d)
            sigma[i, 0] = s0
            sigma[i, 1] = s1
            sigma[i, 2] = s2
            sigma[i, 3] = s3
            sigma[i, 4] = s4
            sigma[i, 5] = s5
            csig[i] = math.sqrt(c * c + 4.0 * mu * (1.0 - d) / (3.0 * rho[i]))
        else:
            sigma[i, 0] = -p
            sigma[i, 1] = -p
            sigma[i, 2] = -p
            sigma[i, 3] = 0.0
            sigma[i, 4] = 0.0
            sigma[i, 5] = 0.0
            csig[i] = c


@njit(cache=True)
def _drucker_prager_limit(p, cbrt_D, u, mat, soften):
    """Y(P, D) of sph.fragmentation.rheology.drucker_prager_yield with the material's constants, softened
    towards melt by sph.fragmentation.rheology.yield_stress if ``soften``."""
    d = cbrt_D * cbrt_D * cbrt_D
    y = drucker_prager_yield(p, d, mat[COHESION], mat[Y0], mat[MU_I], mat[MU_D])
    return yield_stress(y, u, mat[U_MELT], soften)


@njit(parallel=True, cache=True)
def apply_yield(S, rho, u, cbrt_D, mat, soften, radial_return, damage_yield, criterion):
    """Plastic return S <- f S of every particle.

    ``criterion`` YIELD_VON_MISES: the von Mises factor f (sph.fragmentation.rheology.von_mises_factor) with
    the yield stress (1 - D) Y if ``damage_yield`` (damage weakens the material's strength, as
    in OpenSPH's von Mises rheology), otherwise Y (damage acts on the stress instead).
    YIELD_DRUCKER_PRAGER: the radial return onto sqrt(J2) <= Y(P, D) of Collins et al. (2004)
    (sph.fragmentation.rheology.drucker_prager_yield) with the Tillotson pressure of the particle's state.
    ``soften`` scales either Y by max(1 - u/u_melt, 0).
    """
    Y = mat[Y0]
    um = mat[U_MELT]
    for i in prange(S.shape[0]):
        c = cbrt_D[i]
        if criterion == YIELD_DRUCKER_PRAGER:
            p, _ = tillotson(rho[i], u[i], mat)
            Yi = _drucker_prager_limit(p, c, u[i], mat, soften)
            f = drucker_prager_factor(S[i, 0], S[i, 1], S[i, 2], S[i, 3], S[i, 4], S[i, 5], Yi)
        else:
            Yi = Y
            if damage_yield:
                Yi = Y * max(1.0 - c * c * c, 0.0)
            f = von_mises_factor(S[i, 0], S[i, 1], S[i, 2], S[i, 3], S[i, 4], S[i, 5], Yi, u[i],
                                 um, soften, radial_return)
        if f < 1.0:
            for k in range(6):
                S[i, k] *= f


@njit(parallel=True, cache=True)
def shear_active(cbrt_D, u, P, mat, soften, criterion, active):
    """active_i = 1 while particle i can carry deviatoric stress (its yield stress is not zero).

    Von Mises: D < 1 and, with thermal softening, u < u_melt. Drucker-Prager: Y(P, D) > 0,
    so a fully damaged particle under compression (P > 0) stays active.
    """
    um = mat[U_MELT]
    for i in prange(cbrt_D.shape[0]):
        if criterion == YIELD_DRUCKER_PRAGER:
            ok = _drucker_prager_limit(P[i], cbrt_D[i], u[i], mat, soften) > 0.0
        else:
            ok = cbrt_D[i] < 1.0
            if soften and u[i] >= um:
                ok = False
        active[i] = 1 if ok else 0


@njit(parallel=True, cache=True, fastmath=PAIR_FASTMATH, error_model="numpy")
def pair_loop(x, v, m, rho, h, cs, u, P, S, sigma, offsets, index, mat, strength, rotation,
              correction, av_alpha, av_beta, av_eps, conductivity, body, active, restrict,
              corrected_work, drho, dh, du, dS, acc, mu_max):
    """The pair loop: Eqs. (5)-(11) for every particle in one pass over its neighbours.

    Per pair (r = x_i - x_j, h_ij = (h_i + h_j)/2, grad_i W_ij = F r): the velocity
    gradient G_i and kernel moment matrix M_i (step 2 of the module docstring), the
    momentum equation and artificial viscosity (step 3); then, per particle,
    continuity, dh/dt, the energy equation and Hooke's law with the corrected strain
    and rotation rates. sigma (the damaged total stress) is an input: it depends on
    the state only. With ``conductivity`` alpha_u > 0 also the artificial
    conductivity of Price (2008, J. Comput. Phys. 227, 10040, Eq. 28),
    du_i += sum_j m_j alpha_u v_u (u_i - u_j) / rho_ij dW_ij/dr with
    v_u = sqrt(|P_i - P_j| / rho_ij): energy-conserving, off by default (it lets a
    hot point explosion share its heat, see the Sedov test).

    With ``restrict`` (``Numerics.sum_only_undamaged``) the deviatoric stress couples only
    pairs of the same body (``body``) whose particles both still carry shear stress
    (``active``, :func:`shear_active`): such pairs alone enter the velocity gradient of
    Hooke's law, the moment matrix and the deviatoric part of the momentum and energy
    equations, while pressure, artificial viscosity, continuity and dh/dt use every pair
    (OpenSPH's SUM_ONLY_UNDAMAGED). The pair mask is symmetric, so momentum and energy
    stay conserved to round-off.
    """
    mu = mat[MU]
    for i in prange(x.shape[0]):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        hi = h[i]
        rhoi = rho[i]
        ci = cs[i]
        ui = u[i]
        Pi = P[i]
        inv_rhoi = 1.0 / rhoi
        bi = body[i]
        act_i = active[i]
        iso_i = (sigma[i, 0] + sigma[i, 1] + sigma[i, 2]) / 3.0
        t0 = sigma[i, 0] * inv_rhoi
        t1 = sigma[i, 1] * inv_rhoi
        t2 = sigma[i, 2] * inv_rhoi
        t3 = sigma[i, 3] * inv_rhoi
        t4 = sigma[i, 4] * inv_rhoi
        t5 = sigma[i, 5] * inv_rhoi
        # velocity gradient G = sum V_j (v_j - v_i) (x) grad W, moment matrix M (symmetric)
        g00 = 0.0
        g01 = 0.0
        g02 = 0.0
        g10 = 0.0
        g11 = 0.0
        g12 = 0.0
        g20 = 0.0
        g21 = 0.0
        g22 = 0.0
        m00 = 0.0
        m11 = 0.0
        m22 = 0.0
        m01 = 0.0
        m02 = 0.0
        m12 = 0.0
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        heat = 0.0
        mumax = 0.0
        div = 0.0
        for k in range(offsets[i], offsets[i + 1]):
            j = index[k]
            r0 = xi0 - x[j, 0]
            r1 = xi1 - x[j, 1]
            r2 = xi2 - x[j, 2]
            rr = r0 * r0 + r1 * r1 + r2 * r2
            r = math.sqrt(rr)
            hij = 0.5 * (hi + h[j])
            F = grad_factor(r, hij)
            mj = m[j]
            inv_rhoj = 1.0 / rho[j]
            dv0 = vi0 - v[j, 0]
            dv1 = vi1 - v[j, 1]
            dv2 = vi2 - v[j, 2]
            # --- kinematics: V_j grad W
            fv = F * mj * inv_rhoj
            q0 = fv * r0
            q1 = fv * r1
            q2 = fv * r2
            div -= dv0 * q0 + dv1 * q1 + dv2 * q2
            coupled = (not restrict) or (bi == body[j] and act_i and active[j])
            if coupled:
                g00 -= dv0 * q0
                g01 -= dv0 * q1
                g02 -= dv0 * q2
                g10 -= dv1 * q0
                g11 -= dv1 * q1
                g12 -= dv1 * q2
                g20 -= dv2 * q0
                g21 -= dv2 * q1
                g22 -= dv2 * q2
                m00 -= r0 * q0
                m11 -= r1 * q1
                m22 -= r2 * q2
                m01 -= r0 * q1
                m02 -= r0 * q2
                m12 -= r1 * q2
            # --- forces: m_j grad W
            f = F * mj
            w0 = f * r0
            w1 = f * r1
            w2 = f * r2
            # (sigma_i + sigma_j) / (rho_i rho_j); isotropic parts only between uncoupled pairs
            if coupled:
                s0 = t0 * inv_rhoj + sigma[j, 0] * inv_rhoj * inv_rhoi
                s1 = t1 * inv_rhoj + sigma[j, 1] * inv_rhoj * inv_rhoi
                s2 = t2 * inv_rhoj + sigma[j, 2] * inv_rhoj * inv_rhoi
                s3 = t3 * inv_rhoj + sigma[j, 3] * inv_rhoj * inv_rhoi
                s4 = t4 * inv_rhoj + sigma[j, 4] * inv_rhoj * inv_rhoi
                s5 = t5 * inv_rhoj + sigma[j, 5] * inv_rhoj * inv_rhoi
            else:
                s0 = (iso_i + (sigma[j, 0] + sigma[j, 1] + sigma[j, 2]) / 3.0) * inv_rhoj * inv_rhoi
                s1 = s0
                s2 = s0
                s3 = 0.0
                s4 = 0.0
                s5 = 0.0
            vr = dv0 * r0 + dv1 * r1 + dv2 * r2
            pi = 0.0
            if vr < 0.0:
                muij = hij * vr / (rr + av_eps * hij * hij)
                pi = (-av_alpha * 0.5 * (ci + cs[j]) * muij + av_beta * muij * muij) \
                    / (0.5 * (rhoi + rho[j]))
                if -muij > mumax:
                    mumax = -muij
                heat += 0.5 * pi * (dv0 * w0 + dv1 * w1 + dv2 * w2)
            if conductivity > 0.0:
                rbar = 0.5 * (rhoi + rho[j])
                vu = math.sqrt(abs(Pi - P[j]) / rbar)
                # f r = m_j dW/dr <= 0: heat flows from the hotter particle
                heat += conductivity * vu * (ui - u[j]) * f * r / rbar
            a0 += (s0 - pi) * w0 + s3 * w1 + s4 * w2
            a1 += s3 * w0 + (s1 - pi) * w1 + s5 * w2
            a2 += s4 * w0 + s5 * w1 + (s2 - pi) * w2
        acc[i, 0] = a0
        acc[i, 1] = a1
        acc[i, 2] = a2
        mu_max[i] = mumax
        drho[i] = -rhoi * div
        dh[i] = hi * div / 3.0
        # sigma : G with the isotropic part on the divergence of all pairs (= tr G unrestricted)
        du[i] = heat + (iso_i * div + (sigma[i, 0] - iso_i) * g00 + (sigma[i, 1] - iso_i) * g11
                        + (sigma[i, 2] - iso_i) * g22
                        + sigma[i, 3] * (g01 + g10) + sigma[i, 4] * (g02 + g20)
                        + sigma[i, 5] * (g12 + g21)) * inv_rhoi
        if strength:
            c00 = 1.0
            c11 = 1.0
            c22 = 1.0
            c01 = 0.0
            c02 = 0.0
            c12 = 0.0
            if correction:
                b00 = m11 * m22 - m12 * m12
                b01 = m02 * m12 - m01 * m22
                b02 = m01 * m12 - m02 * m11
                det = m00 * b00 + m01 * b01 + m02 * b02
                if det > CORRECTION_MIN_DET:
                    inv = 1.0 / det
                    c00 = b00 * inv
                    c01 = b01 * inv
                    c02 = b02 * inv
                    c11 = (m00 * m22 - m02 * m02) * inv
                    c12 = (m01 * m02 - m00 * m12) * inv
                    c22 = (m00 * m11 - m01 * m01) * inv
            # L = G C (C = M^-1 symmetric): the corrected velocity gradient
            l00 = g00 * c00 + g01 * c01 + g02 * c02
            l01 = g00 * c01 + g01 * c11 + g02 * c12
            l02 = g00 * c02 + g01 * c12 + g02 * c22
            l10 = g10 * c00 + g11 * c01 + g12 * c02
            l11 = g10 * c01 + g11 * c11 + g12 * c12
            l12 = g10 * c02 + g11 * c12 + g12 * c22
            l20 = g20 * c00 + g21 * c01 + g22 * c02
            l21 = g20 * c01 + g21 * c11 + g22 * c12
            l22 = g20 * c02 + g21 * c12 + g22 * c22
            d0, d1, d2, d3, d4, d5 = deviatoric_stress_rate(
                S[i, 0], S[i, 1], S[i, 2], S[i, 3], S[i, 4], S[i, 5],
                l00, l11, l22, 0.5 * (l01 + l10), 0.5 * (l02 + l20), 0.5 * (l12 + l21),
                0.5 * (l01 - l10), 0.5 * (l02 - l20), 0.5 * (l12 - l21), mu, rotation)
            dS[i, 0] = d0
            dS[i, 1] = d1
            dS[i, 2] = d2
            dS[i, 3] = d3
            dS[i, 4] = d4
            dS[i, 5] = d5
            if corrected_work:
                du[i] = heat + (iso_i * div + (sigma[i, 0] - iso_i) * l00
                                + (sigma[i, 1] - iso_i) * l11 + (sigma[i, 2] - iso_i) * l22
                                + sigma[i, 3] * (l01 + l10) + sigma[i, 4] * (l02 + l20)
                                + sigma[i, 5] * (l12 + l21)) * inv_rhoi
        else:
            for c in range(6):
                dS[i, c] = 0.0


@njit(parallel=True, cache=True)
def damage_derivative(sigma, cbrt_D, m, rho, h, cs, pid, flaw_offsets, flaw_thresholds,
                      n_act_max, mat, mode, floor, cg_which, radius_factor, dcbrt):
    """d D^(1/3)/dt of every particle (sph.fragmentation.damage); updates the irreversible n_act_max.

    ``pid`` maps the solver's (spatially sorted) particle order to the flaw rows.
    ``radius_factor``: R_s = radius_factor h, or the volume radius (3 m / 4 pi rho)^(1/3) if 0.
    """
    E = mat[YOUNG]
    for i in prange(sigma.shape[0]):
        d = cbrt_D[i] * cbrt_D[i] * cbrt_D[i]
        smax = 0.0
        for c in range(6):
            smax = max(smax, abs(sigma[i, c]))
        # below ~1e-90 Pa the closed-form eigenvalue of sph.fragmentation.damage underflows (0/0);
        # such a stress is no tension at all
        eps = dmg.max_tensile_strain(sigma[i], E, d) if smax > TINY_STRESS else 0.0
        p = pid[i]
        n_act = dmg.active_flaws(eps, flaw_offsets, flaw_thresholds, p)
        if n_act > n_act_max[p]:
            n_act_max[p] = n_act
        n_flaws = flaw_offsets[p + 1] - flaw_offsets[p]
        if radius_factor > 0.0:
            Rs = radius_factor * h[i]
        else:
            Rs = dmg.damage_radius(m[i], rho[i])
        cg = dmg.crack_speed(mat, rho[i], cs[i], d, cg_which)
        dcbrt[i] = dmg.damage_rate(cbrt_D[i], n_act, n_flaws, eps, Rs, cg, mode, floor)


@njit(parallel=True, cache=True)
def limit_damage(cbrt_D, pid, flaw_offsets, n_act_max, mode, floor):
    """Clip D^(1/3) to [0, damage_max^(1/3)] after an update (sph.fragmentation.damage.limit_cbrt_damage)."""
    for i in prange(cbrt_D.shape[0]):
        p = pid[i]
        n_flaws = flaw_offsets[p + 1] - flaw_offsets[p]
        cbrt_D[i] = dmg.limit_cbrt_damage(cbrt_D[i], n_act_max[p], n_flaws, mode, floor)


def damage_mode(numerics) -> tuple[int, float, int, float]:
    """``(mode, floor, crack_speed_code, radius_factor)`` for the damage kernels from Numerics."""
    law = {"cbrt_n": dmg.RATE_CBRT_N, "independent": dmg.RATE_INDEPENDENT,
           "linear_n": dmg.RATE_LINEAR_N}[numerics.damage_rate_law]
    mode = law
    if numerics.damage_cap_activated:
        mode |= dmg.CAP_ACTIVATED_FRACTION
    floor = dmg.APPENDIX_C_FLOOR
    if numerics.damage_limit is not None:
        mode |= dmg.FLOOR_APPENDIX_C
        floor = numerics.damage_limit
    cg = {"longitudinal": dmg.CG_LONGITUDINAL, "longitudinal_local": dmg.CG_LONGITUDINAL_LOCAL,
          "eos": dmg.CG_EOS}[numerics.crack_speed]
    radius = dmg.damage_radius_factor(numerics.damage_radius)
    return mode, float(floor), cg, radius
