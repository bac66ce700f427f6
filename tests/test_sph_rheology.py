"""sph.fragmentation.rheology: von Mises and Drucker-Prager yielding, damaged stress limits, Hooke's law with
Jaumann rotation."""
import math

import numpy as np
import pytest

from sph.fragmentation.rheology import (damaged_stress, deviatoric_stress_rate, double_dot,
                          drucker_prager_factor, drucker_prager_yield, von_mises_factor,
                          yield_stress)

Y0, U_MELT = 3.5e9, 3.4e6


def traceless(rng, scale):
    a = rng.normal(size=(3, 3)) * scale
    a = 0.5 * (a + a.T)
    a -= np.trace(a) / 3 * np.eye(3)
    return a


def six(a):
    return (a[0, 0], a[1, 1], a[2, 2], a[0, 1], a[0, 2], a[1, 2])


def full(s):
    xx, yy, zz, xy, xz, yz = s
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def von_mises(a):
    return math.sqrt(1.5 * np.sum(a * a))   # sqrt(3 J2)


def f(s, u=0.0, soften=False, radial=False):
    return von_mises_factor(*[float(x) for x in s], Y0, float(u), U_MELT, soften, radial)


def test_double_dot_counts_off_diagonals_twice():
    a = traceless(np.random.default_rng(0), 1.0)
    assert double_dot(*six(a), *six(a)) == pytest.approx(np.sum(a * a), rel=1e-14)


def test_below_yield_factor_is_one():
    rng = np.random.default_rng(1)
    for _ in range(20):
        a = traceless(rng, 1.0)
        a *= 0.99 * Y0 / von_mises(a)
        assert f(six(a)) == 1.0 and f(six(a), radial=True) == 1.0
    assert f((0.0,) * 6) == 1.0


def test_above_yield_paper_factor_and_radial_return():
    rng = np.random.default_rng(2)
    for scale in (1.01, 2.0, 10.0):
        a = traceless(rng, 1.0)
        a *= scale * Y0 / von_mises(a)
        ss = np.sum(a * a)
        # the paper's factor f = Y0^2 / (3/2 S:S)
        assert f(six(a)) == pytest.approx(Y0**2 / (1.5 * ss), rel=1e-13)
        # ... which leaves the stress inside the yield surface at Y0^2/sqrt(3 J2)
        assert von_mises(f(six(a)) * a) == pytest.approx(Y0 / scale, rel=1e-12)
        # radial return scales S exactly onto the yield surface
        assert von_mises(f(six(a), radial=True) * a) == pytest.approx(Y0, rel=1e-12)


def test_thermal_softening():
    assert yield_stress(Y0, 0.5 * U_MELT, U_MELT, True) == pytest.approx(0.5 * Y0)
    assert yield_stress(Y0, 2.0 * U_MELT, U_MELT, True) == 0.0
    assert yield_stress(Y0, 0.5 * U_MELT, U_MELT, False) == Y0
    a = traceless(np.random.default_rng(3), 1.0)
    a *= 0.8 * Y0 / von_mises(a)           # elastic when cold ...
    assert f(six(a), u=0.0, soften=True) == 1.0
    # ... yields at u = u_melt / 2 where Y = Y0 / 2
    assert von_mises(f(six(a), u=0.5 * U_MELT, soften=True, radial=True) * a) == pytest.approx(0.5 * Y0)
    assert f(six(a), u=1.5 * U_MELT, soften=True) == 0.0   # molten: no shear strength


S6 = (1e8, -3e8, 2e8, 5e7, -4e7, 2.5e7)


@pytest.mark.parametrize("P", [-2e8, 3e8])
def test_undamaged_stress_unchanged(P):
    sig = damaged_stress(P, *S6, 1.0, 0.0)
    expected = full(S6) - P * np.eye(3)
    assert np.allclose(full(sig), expected, rtol=0, atol=1e-6)


def test_fully_damaged_carries_no_tension_keeps_compression():
    sig = damaged_stress(-2e8, *S6, 1.0, 1.0)       # tension: nothing left
    assert np.all(np.array(sig) == 0.0)
    sig = damaged_stress(3e8, *S6, 1.0, 1.0)        # compression: the pressure survives
    assert np.allclose(full(sig), -3e8 * np.eye(3), rtol=0, atol=1e-6)


def test_partial_damage_and_yield_factor():
    D, fac = 0.3, 0.6
    for P in (-2e8, 3e8):
        sig = damaged_stress(P, *S6, fac, D)
        p_term = (1 - D) * P if P < 0 else P
        expected = (1 - D) * fac * full(S6) - p_term * np.eye(3)
        assert np.allclose(full(sig), expected, rtol=1e-14, atol=1e-6)
    # out-of-range damage is clipped, not extrapolated
    assert damaged_stress(-2e8, *S6, 1.0, 1.5) == damaged_stress(-2e8, *S6, 1.0, 1.0)
    assert damaged_stress(-2e8, *S6, 1.0, -0.5) == damaged_stress(-2e8, *S6, 1.0, 0.0)


MU = 2.27e10


def test_hooke_rate_is_twice_mu_deviatoric_strain_rate():
    e = np.array([[1.0, 0.2, -0.3], [0.2, -0.5, 0.4], [-0.3, 0.4, 2.0]])
    rate = deviatoric_stress_rate(*S6, *six(e), 0.0, 0.0, 0.0, MU, True)
    expected = 2 * MU * (e - np.trace(e) / 3 * np.eye(3))
    assert np.allclose(full(rate), expected, rtol=1e-14)
    assert abs(rate[0] + rate[1] + rate[2]) < 1e-14 * MU


def _rotation_rate(axis, omega):
    """R_ab = 1/2 (dv_a/dx_b - dv_b/dx_a) for rigid rotation v = omega x r."""
    w = omega * np.asarray(axis, float) / np.linalg.norm(axis)
    grad_v = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])   # dv_a/dx_b
    R = 0.5 * (grad_v - grad_v.T)
    return R, (R[0, 1], R[0, 2], R[1, 2])


def _rotate_stress(s6, r3, t_end, n, rotation):
    """Integrate dS/dt (zero strain rate) with RK4."""
    s = np.array(s6, float)
    dt = t_end / n
    z = (0.0,) * 6

    def rhs(x):
        return np.array(deviatoric_stress_rate(*x, *z, *r3, MU, rotation))

    for _ in range(n):
        k1 = rhs(s)
        k2 = rhs(s + 0.5 * dt * k1)
        k3 = rhs(s + 0.5 * dt * k2)
        k4 = rhs(s + dt * k3)
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def test_jaumann_terms_rotate_stress_with_the_body():
    """Rigid rotation: no strain rate, so S must co-rotate, S(t) = Q S0 Q^T, invariants fixed."""
    axis, omega, t = (1.0, 2.0, 0.5), 3.0, 0.4
    R, r3 = _rotation_rate(axis, omega)
    s_rot = _rotate_stress(S6, r3, t, 400, True)
    # exact rotation matrix Q = exp(R t)
    from scipy.linalg import expm
    Q = expm(R * t)
    expected = Q @ full(S6) @ Q.T
    assert np.allclose(full(s_rot), expected, rtol=0, atol=1e-6 * np.abs(S6).max())
    assert np.sum(full(s_rot) ** 2) == pytest.approx(np.sum(full(S6) ** 2), rel=1e-9)
    # without the rotation terms S stays fixed in space, i.e. it is wrong in the body frame
    s_fixed = _rotate_stress(S6, r3, t, 10, False)
    assert np.allclose(s_fixed, S6)
    assert np.abs(full(s_fixed) - expected).max() > 0.1 * np.abs(S6).max()


# ---------------------------------------------------------------- Drucker-Prager (Collins 2004)
YC, MU_I, MU_D = 9e7, 2.0, 0.8


def dp(P, D):
    return drucker_prager_yield(float(P), float(D), YC, Y0, MU_I, MU_D)


def test_drucker_prager_intact_branch():
    assert dp(0.0, 0.0) == YC                                    # cohesion at P = 0
    P = 1e8                                                       # Lundborg curve, by hand
    assert dp(P, 0.0) == pytest.approx(YC + MU_I * P / (1 + MU_I * P / (Y0 - YC)), rel=1e-15)
    assert dp(1e13, 0.0) == pytest.approx(Y0, rel=1e-3)           # saturates at the von Mises limit
    assert dp(-0.5 * YC / MU_I, 0.0) == pytest.approx(0.5 * YC)   # tension lowers it linearly
    assert dp(-YC, 0.0) == 0.0                                    # and never below zero


def test_drucker_prager_damaged_branch_and_interpolation():
    assert dp(1e8, 1.0) == pytest.approx(MU_D * 1e8)              # dry friction
    assert dp(-1e8, 1.0) == 0.0                                   # broken rock: no tension, no strength
    assert dp(0.0, 1.0) == 0.0
    P = 1e8
    yi, yd = dp(P, 0.0), MU_D * P
    assert dp(P, 0.25) == pytest.approx(0.75 * yi + 0.25 * yd, rel=1e-14)
    # where friction exceeds the intact strength (very high P), the intact curve holds whatever D
    P = 2e10
    assert MU_D * P > dp(P, 0.0)
    assert dp(P, 1.0) == dp(P, 0.0) == dp(P, 0.5)
    # the damaged pressure in tension: (1 - D) P enters the intact branch
    assert dp(-2e7, 0.5) == pytest.approx(0.5 * (YC + MU_I * (-1e7)) + 0.5 * MU_D * (-1e7))


def test_drucker_prager_factor_returns_onto_sqrt_j2():
    rng = np.random.default_rng(11)
    for _ in range(20):
        a = traceless(rng, 1e9)
        Y = 10 ** rng.uniform(6, 9)
        fac = drucker_prager_factor(*six(a), Y)
        j2 = 0.5 * np.sum(a * a)
        assert fac == pytest.approx(min(Y / math.sqrt(j2), 1.0), rel=1e-14)
        assert math.sqrt(0.5 * np.sum((fac * a) ** 2)) <= Y * (1 + 1e-12)
    assert drucker_prager_factor(*six(traceless(rng, 1.0)), 0.0) == 0.0
    assert drucker_prager_factor(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) == 1.0
