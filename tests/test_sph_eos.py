"""sph.fragmentation.eos: Tillotson branches against hand formulae, continuity, sound speed, ideal gas."""
import math

import numpy as np
import pytest

from sph.fragmentation import materials as M
from sph.fragmentation.eos import compute_pressure, ideal_gas, tillotson

MAT = M.basalt().as_array()
RHO0, A, B = 2700.0, 2.67e10, 2.67e10
U0, UIV, UCV = 4.87e8, 4.72e6, 1.82e7
a, b, alpha, beta = 0.5, 1.5, 5.0, 5.0


def P_of(rho, u):
    return tillotson(float(rho), float(u), MAT)[0]


def cs_of(rho, u):
    return tillotson(float(rho), float(u), MAT)[1]


# independent hand formulae (Melosh 1989 / Benz & Asphaug 1999 notation)
def hand_compressed(rho, u):
    eta = rho / RHO0
    mu = eta - 1
    omega = u / (U0 * eta**2) + 1
    return (a + b / omega) * rho * u + A * mu + B * mu**2


def hand_expanded(rho, u):
    eta = rho / RHO0
    mu = eta - 1
    omega = u / (U0 * eta**2) + 1
    nu = 1 / eta - 1
    return a * rho * u + (b * rho * u / omega + A * mu * math.exp(-beta * nu)) * math.exp(-alpha * nu**2)


def test_published_cold_values():
    # REFERENCE-FACTS: P(3000, 0) = 3.296296e9 Pa, P(2600, 0) = -9.5226e8 Pa
    assert P_of(3000.0, 0.0) == pytest.approx(3.296296e9, rel=1e-5)
    assert P_of(2600.0, 0.0) == pytest.approx(-9.5226e8, rel=1e-5)
    assert P_of(RHO0, 0.0) == 0.0
    # at rho0, u = 0 the sound speed is the bulk sound speed sqrt(A/rho0)
    assert cs_of(RHO0, 0.0) == pytest.approx(math.sqrt(A / RHO0), rel=1e-12)


@pytest.mark.parametrize("rho,u", [(3000.0, 1e6), (3500.0, 5e7), (2800.0, 3e8)])
def test_compressed_branch(rho, u):
    assert P_of(rho, u) == pytest.approx(hand_compressed(rho, u), rel=1e-12)


@pytest.mark.parametrize("rho,u", [(2500.0, 1e6), (2000.0, 4.0e6), (500.0, 1e3)])
def test_cold_expanded_branch(rho, u):
    assert P_of(rho, u) == pytest.approx(hand_compressed(rho, u), rel=1e-12)


@pytest.mark.parametrize("rho,u", [(2000.0, 2e7), (1000.0, 1e8), (100.0, 5e8)])
def test_expanded_branch(rho, u):
    assert P_of(rho, u) == pytest.approx(hand_expanded(rho, u), rel=1e-12)


@pytest.mark.parametrize("rho,u", [(2000.0, 1e7), (1000.0, 6e6), (2300.0, 1.5e7)])
def test_hybrid_branch(rho, u):
    w = (u - UIV) / (UCV - UIV)
    expected = w * hand_expanded(rho, u) + (1 - w) * hand_compressed(rho, u)
    assert P_of(rho, u) == pytest.approx(expected, rel=1e-12)
    # and it really differs from both end forms (the test would catch a missing branch)
    assert abs(expected - hand_compressed(rho, u)) > 1e-3 * abs(expected)
    assert abs(expected - hand_expanded(rho, u)) > 1e-3 * abs(expected)


def _jump(f, x, eps=1e-10):
    """|f(x+) - f(x-)| relative to max(|f|, A): a smooth f gives ~eps, a branch jump O(1)."""
    lo, hi = f(x * (1 - eps)), f(x * (1 + eps))
    return abs(hi - lo) / max(abs(hi), abs(lo), A)


@pytest.mark.parametrize("rho", [100.0, 1000.0, 2000.0, 2690.0])
def test_continuity_in_u(rho):
    assert _jump(lambda u: P_of(rho, u), UIV) < 1e-6
    assert _jump(lambda u: P_of(rho, u), UCV) < 1e-6


@pytest.mark.parametrize("u", [0.0, 1e6, UIV, 1e7, UCV, 5e7, 1e9])
def test_continuity_in_rho_at_rho0(u):
    assert _jump(lambda r: P_of(r, u), RHO0) < 1e-6


def _grid():
    rho = np.concatenate([[0.0, 1e-300, 1e-100, 1e-10, 1e-3], np.linspace(1.0, 2e4, 301),
                          np.logspace(0, 6, 61), [RHO0 * (1 - 1e-12), RHO0, RHO0 * (1 + 1e-12)]])
    u = np.concatenate([[0.0, 1e-300, 1e-10], np.logspace(-3, 20, 93), np.linspace(0, 3e7, 121),
                        [UIV, UCV, 1e300]])
    R, U = np.meshgrid(rho, u, indexing="ij")
    return R.ravel().copy(), U.ravel().copy()


def test_finite_everywhere_and_positive_sound_speed():
    rho, u = _grid()
    P = np.empty_like(rho)
    cs = np.empty_like(rho)
    compute_pressure(rho, u, MAT, P, cs)
    assert np.all(np.isfinite(P)), (rho[~np.isfinite(P)][:5], u[~np.isfinite(P)][:5])
    assert np.all(np.isfinite(cs))
    assert np.all(cs >= MAT[M.CS_MIN] * (1 - 1e-15))
    # the floor is active somewhere (tension / expanded states) but not everywhere
    at_floor = np.isclose(cs, MAT[M.CS_MIN], rtol=1e-12)
    assert 0 < at_floor.sum() < at_floor.size // 2


def test_compute_pressure_matches_scalar():
    rho, u = _grid()
    idx = np.random.default_rng(1).choice(rho.size, 200, replace=False)
    P = np.empty_like(rho)
    cs = np.empty_like(rho)
    compute_pressure(rho, u, MAT, P, cs)
    for i in idx:
        assert (P[i], cs[i]) == tillotson(rho[i], u[i], MAT)


@pytest.mark.parametrize("rho,u", [(3000.0, 1e6), (2500.0, 1e5), (2000.0, 3e7), (1000.0, 1e8),
                                   (2000.0, 1e7), (2600.0, 1.2e7), (2800.0, 2e8)])
def test_sound_speed_is_adiabatic_derivative(rho, u):
    """c^2 = dP/drho|_u + P/rho^2 dP/du|_rho, checked by central differences of P."""
    hr, hu = rho * 1e-6, u * 1e-6
    dPdrho = (P_of(rho + hr, u) - P_of(rho - hr, u)) / (2 * hr)
    dPdu = (P_of(rho, u + hu) - P_of(rho, u - hu)) / (2 * hu)
    c2 = dPdrho + P_of(rho, u) / rho**2 * dPdu
    assert c2 > MAT[M.CS_MIN] ** 2  # chosen points are above the floor
    assert cs_of(rho, u) ** 2 == pytest.approx(c2, rel=1e-5)


def test_sound_speed_floor_in_tension():
    # cold, strongly expanded basalt: c^2 from the formula is negative -> floor
    rho, u = 1000.0, 0.0
    hr = 1e-3
    c2 = (P_of(rho + hr, u) - P_of(rho - hr, u)) / (2 * hr) + P_of(rho, u) / rho * (a + b)
    assert c2 < MAT[M.CS_MIN] ** 2
    assert cs_of(rho, u) == pytest.approx(MAT[M.CS_MIN], rel=1e-15)


def test_limits_at_zero_density():
    assert P_of(0.0, 0.0) == pytest.approx(B - A)          # cold branch: A mu + B mu^2 at mu = -1
    assert P_of(0.0, 1e8) == 0.0                           # expanded branch vanishes
    assert cs_of(0.0, 1e9) == pytest.approx(math.sqrt(a * (1 + a) * 1e9))  # limit rho -> 0+
    assert cs_of(1e-200, 1e9) == pytest.approx(cs_of(0.0, 1e9), rel=1e-9)


def test_negative_inputs_clamped():
    assert tillotson(-5.0, 1e7, MAT) == tillotson(0.0, 1e7, MAT)
    assert tillotson(3000.0, -1.0, MAT) == tillotson(3000.0, 0.0, MAT)


def test_ideal_gas():
    P, cs = ideal_gas(2.0, 3.0, 5.0 / 3.0)
    assert P == pytest.approx(2.0 / 3.0 * 2.0 * 3.0)
    assert cs == pytest.approx(math.sqrt(5.0 / 3.0 * 2.0 / 3.0 * 3.0))
    assert cs == pytest.approx(math.sqrt(5.0 / 3.0 * P / 2.0))   # c^2 = gamma P / rho
    assert ideal_gas(1.0, -1.0, 1.4) == (0.0, 0.0)
