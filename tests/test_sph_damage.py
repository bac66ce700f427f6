"""sph.fragmentation.damage: Weibull flaws, activation, Grady-Kipp growth against analytic D^(1/3)(t)."""
import math

import numpy as np
import pytest

from sph.fragmentation import damage as dm
from sph.fragmentation.damage import (active_flaws, crack_speed, damage_max, damage_radius, damage_rate,
                        limit_cbrt_damage, max_principal, max_tensile_strain, sample_flaws)
from sph.fragmentation.materials import C_LONG, TIL_A, TIL_B, U_MELT, Y0, YOUNG, basalt
from sph.fragmentation.rheology import damaged_stress

MAT = basalt().as_array()
K, M = 4.0e35, 9.0
V = 4.0 / 3.0 * math.pi * 5000.0**3     # 10 km target


def harmonic(n):
    return float(np.sum(1.0 / np.arange(1, n + 1)))


# ---------------------------------------------------------------- flaws
def test_every_particle_has_a_flaw_and_csr_is_consistent():
    f = sample_flaws(5000, V, K, M, 7)
    assert f.count.min() >= 1
    assert f.offsets[0] == 0 and f.offsets[-1] == f.total
    assert np.array_equal(np.diff(f.offsets), f.count)
    assert f.offsets.dtype == np.int64 and f.thresholds.dtype == np.float64
    for i in range(0, 5000, 97):
        assert np.all(np.diff(f.of(i)) > 0)            # ascending within a particle
    assert np.array_equal(f.weakest, [f.of(i)[0] for i in range(5000)])


def test_thresholds_follow_weibull_sequence():
    f = sample_flaws(3000, V, K, M, 11)
    j = np.arange(1, f.total + 1)
    expected = (j / (K * V)) ** (1.0 / M)
    assert np.allclose(np.sort(f.thresholds), expected, rtol=1e-12, atol=0)
    # sampling stops exactly when the last particle gets its first flaw: the largest
    # threshold is the only flaw of its particle
    owner_of_max = np.searchsorted(f.offsets, np.argmax(f.thresholds), side="right") - 1
    assert f.count[owner_of_max] == 1


def test_total_is_n_harmonic_number_on_average():
    n, seeds = 1000, 200
    totals = np.array([sample_flaws(n, V, K, M, s).total for s in range(seeds)])
    mean, se = totals.mean(), totals.std(ddof=1) / math.sqrt(seeds)
    expected = n * harmonic(n)                            # 7485.5
    assert abs(mean - expected) < 4 * se, (mean, expected, se)
    # coupon collector: s.d. -> pi N / sqrt(6)
    assert totals.std(ddof=1) == pytest.approx(math.pi * n / math.sqrt(6), rel=0.25)


def test_assignment_is_uniform():
    # particles are equivalent: the number of flaws per particle has the same mean in
    # both halves of the index range (catches an index-biased draw)
    f = sample_flaws(20000, V, K, M, 3)
    a, b = f.count[:10000].mean(), f.count[10000:].mean()
    assert abs(a - b) < 0.1 * 0.5 * (a + b)


def test_reproducible_and_generator_accepted():
    a = sample_flaws(500, V, K, M, 5)
    b = sample_flaws(500, V, K, M, np.random.default_rng(5))
    assert np.array_equal(a.thresholds, b.thresholds) and np.array_equal(a.offsets, b.offsets)
    c = sample_flaws(500, V, K, M, 6)
    assert not np.array_equal(a.offsets, c.offsets)
    one = sample_flaws(1, V, K, M, 0)
    assert one.total == 1 and one.thresholds[0] == pytest.approx((1 / (K * V)) ** (1 / M))


@pytest.mark.parametrize("kw,name", [({"n_particles": 0}, "n_particles"),
                                     ({"n_particles": 2.5}, "n_particles"),
                                     ({"volume": -1.0}, "volume"),
                                     ({"k": 0.0}, "k"), ({"m": float("nan")}, "m")])
def test_bad_input(kw, name):
    args = {"n_particles": 10, "volume": V, "k": K, "m": M}
    args.update(kw)
    with pytest.raises(ValueError, match=name):
        sample_flaws(args["n_particles"], args["volume"], args["k"], args["m"], 0)


def test_active_flaws_counts_thresholds_strictly_below():
    f = sample_flaws(200, V, K, M, 1)
    rng = np.random.default_rng(0)
    for i in range(200):
        th = f.of(i)
        for eps in np.concatenate([th, rng.uniform(0, 1.2 * th.max(), 5), [0.0, -1.0, 1.0]]):
            assert active_flaws(float(eps), f.offsets, f.thresholds, i) == np.sum(th < eps)


# ---------------------------------------------------------------- strain
def test_max_principal_matches_eigvalsh():
    rng = np.random.default_rng(4)
    for scale in (1.0, 1e9):
        for _ in range(300):
            a = rng.normal(size=(3, 3)) * scale
            a = 0.5 * (a + a.T)
            got = max_principal(a[0, 0], a[1, 1], a[2, 2], a[0, 1], a[0, 2], a[1, 2])
            assert got == pytest.approx(np.linalg.eigvalsh(a).max(), rel=1e-9, abs=1e-9 * scale)
    assert max_principal(3.0, -1.0, 2.0, 0.0, 0.0, 0.0) == 3.0      # diagonal
    assert max_principal(2.0, 2.0, 2.0, 0.0, 0.0, 0.0) == 2.0       # isotropic


def test_max_tensile_strain():
    E = MAT[YOUNG]
    sig = np.array([2e7, -1e7, 0.0, 0.0, 0.0, 0.0])
    assert max_tensile_strain(sig, E, 0.0) == pytest.approx(2e7 / E)
    assert max_tensile_strain(sig, E, 0.5) == pytest.approx(2e7 / (0.5 * E))
    assert max_tensile_strain(np.array([-1e8, -2e8, -3e8, 1e7, 0.0, 0.0]), E, 0.0) == 0.0
    assert max_tensile_strain(np.zeros(6), E, 1.0) == 0.0
    assert max_tensile_strain((2e7, 0.0, 0.0, 0.0, 0.0, 0.0), E, 0.0) == pytest.approx(2e7 / E)


# ---------------------------------------------------------------- growth
CG = 0.4 * 4593.339246354309
RS = 50.0


def test_crack_speed_and_radius():
    assert crack_speed(MAT, 2700.0, 1000.0, 0.0, dm.CG_LONGITUDINAL) == pytest.approx(0.4 * 4593.3, rel=1e-4)
    assert crack_speed(MAT, 2700.0, 1000.0, 0.0, dm.CG_LONGITUDINAL_LOCAL) == pytest.approx(0.4 * 4593.3, rel=1e-4)
    assert crack_speed(MAT, 2700.0, 1000.0, 1.0, dm.CG_LONGITUDINAL_LOCAL) == pytest.approx(0.4 * 3144.7, rel=1e-4)
    assert crack_speed(MAT, 2700.0, 1000.0, 0.0, dm.CG_EOS) == pytest.approx(400.0)
    assert damage_radius(4.0 / 3.0 * math.pi * 2700.0 * 8.0, 2700.0) == pytest.approx(2.0)


@pytest.mark.parametrize("law,factor", [(dm.RATE_CBRT_N, 5 ** (1 / 3)), (dm.RATE_INDEPENDENT, 1.0),
                                        (dm.RATE_LINEAR_N, 5.0)])
def test_rate_laws(law, factor):
    assert damage_rate(0.0, 5, 8, 1e-3, RS, CG, law) == pytest.approx(factor * CG / RS)
    assert damage_rate(0.0, 0, 8, 1e-3, RS, CG, law) == 0.0          # nothing active
    assert damage_rate(0.0, 5, 8, 0.0, RS, CG, law) == 0.0           # no tension
    assert damage_rate(1.0, 5, 8, 1e-3, RS, CG, law) == 0.0          # fully damaged


def _grow(flaws, i, sigma_fn, t_end, n_steps, mode, E=5.306e10):
    """Forward-Euler D^(1/3) of particle i under the stress sigma_fn(t) of intact material."""
    dt = t_end / n_steps
    c = 0.0
    n_max = 0
    n_flaws = flaws.count[i]
    out = np.empty(n_steps + 1)
    out[0] = 0.0
    for s in range(n_steps):
        D = c ** 3
        P, s6 = sigma_fn(s * dt)
        sig = damaged_stress(P, *s6, 1.0, D)        # the stress the damaged particle carries
        eps = max_tensile_strain(np.array(sig), E, D)
        n_act = active_flaws(eps, flaws.offsets, flaws.thresholds, i)
        n_max = max(n_max, n_act)
        c = limit_cbrt_damage(c + dt * damage_rate(c, n_act, n_flaws, eps, RS, CG, mode),
                              n_max, n_flaws, mode)
        out[s + 1] = c
    return out


def _uniaxial_tension(eps_of_t, E=5.306e10):
    """Hydrostatic + deviatoric split of a uniaxial stress E eps along x (sigma_1 = E eps)."""
    def fn(t):
        s = E * eps_of_t(t)
        return -s / 3.0, (2 * s / 3, -s / 3, -s / 3, 0.0, 0.0, 0.0)
    return fn


def test_constant_strain_above_all_thresholds_follows_analytic_growth():
    f = sample_flaws(50, V, K, M, 2)
    i = int(np.argmax(f.count))
    n = f.count[i]
    eps0 = 1.5 * f.of(i)[-1]
    t_full = RS / (n ** (1 / 3) * CG)                 # D^(1/3) = n^(1/3) c_g t / R_s reaches 1
    t = np.linspace(0, 1.5 * t_full, 3001)
    got = _grow(f, i, _uniaxial_tension(lambda _t: eps0), t[-1], 3000, dm.DEFAULT_MODE)
    analytic = np.minimum(n ** (1 / 3) * CG * t / RS, 1.0)
    mid = (t > 0.05 * t_full)
    assert np.allclose(got[mid], analytic[mid], rtol=0.01)
    assert got[-1] == 1.0 and np.all(got <= 1.0)
    # the damaged particle still "feels" the same strain: sigma shrinks by (1 - D), E_eff too,
    # so growth did not stall as D increased (checked by the analytic match above)


def test_ramped_strain_activates_flaws_one_by_one():
    """eps = a t: D^(1/3)(t) = (c_g / R_s) * integral of n_act(t')^(1/3) dt' (piecewise)."""
    f = sample_flaws(50, V, K, M, 9)
    i = int(np.argmax(f.count))
    th = f.of(i)
    a = th[-1] / 2e-3                                # all flaws active after 2 ms
    t_end = 3e-3
    n_steps = 30000
    got = _grow(f, i, _uniaxial_tension(lambda t: a * t), t_end, n_steps, dm.RATE_CBRT_N)  # no cap
    t = np.linspace(0, t_end, n_steps + 1)
    t_on = th / a
    integral = np.zeros_like(t)
    for k in range(len(th)):
        nxt = t_on[k + 1] if k + 1 < len(th) else np.inf
        integral += (k + 1) ** (1 / 3) * np.clip(np.minimum(t, nxt) - t_on[k], 0, None)
    analytic = np.minimum(CG / RS * integral, 1.0)
    ok = analytic > 0.05
    assert ok.sum() > 1000
    assert np.allclose(got[ok], analytic[ok], rtol=0.01)


def test_cap_by_activated_fraction():
    f = sample_flaws(50, V, K, M, 2)
    i = int(np.argmax(f.count))
    th = f.of(i)
    n = len(th)
    assert n >= 3
    eps0 = 0.5 * (th[1] + th[2])                      # exactly 2 flaws active
    t_end = 10 * RS / CG
    capped = _grow(f, i, _uniaxial_tension(lambda _t: eps0), t_end, 2000, dm.DEFAULT_MODE)
    assert capped[-1] ** 3 == pytest.approx(2 / n, rel=1e-12)
    assert np.all(capped ** 3 <= 2 / n * (1 + 1e-12))
    free = _grow(f, i, _uniaxial_tension(lambda _t: eps0), t_end, 2000, dm.RATE_CBRT_N)
    assert free[-1] == 1.0


def test_appendix_c_floor():
    mode = dm.DEFAULT_MODE | dm.FLOOR_APPENDIX_C
    assert damage_max(5, 5, mode) == 1.0 - 1e-12
    assert damage_max(5, 5, dm.RATE_CBRT_N | dm.FLOOR_APPENDIX_C, 1e-6) == 1.0 - 1e-6
    f = sample_flaws(20, V, K, M, 2)
    i = int(np.argmax(f.count))
    got = _grow(f, i, _uniaxial_tension(lambda _t: 2 * f.of(i)[-1]), 10 * RS / CG, 500, mode)
    assert 1.0 - got[-1] ** 3 >= 1e-12 * (1 - 1e-3)
    assert got[-1] ** 3 == pytest.approx(1 - 1e-12, abs=1e-15)


def test_no_growth_under_compression():
    f = sample_flaws(20, V, K, M, 2)
    i = 0
    def compress(t):   # strong compression with a large deviatoric part
        return 1e9, (2e8, -1e8, -1e8, 5e7, 0.0, 0.0)
    got = _grow(f, i, compress, 1e-2, 200, dm.DEFAULT_MODE)
    assert np.all(got == 0.0)


def test_damage_never_exceeds_one_and_never_decreases():
    rng = np.random.default_rng(8)
    for mode in (dm.RATE_CBRT_N, dm.RATE_LINEAR_N, dm.DEFAULT_MODE):
        for _ in range(200):
            n_fl = int(rng.integers(1, 30))
            n_act = int(rng.integers(0, n_fl + 1))
            c0 = float(rng.uniform(0, 1))
            rate = damage_rate(c0, n_act, n_fl, 1e-3, RS, CG, mode)
            assert rate >= 0.0
            c1 = limit_cbrt_damage(c0 + 10.0 * rate, n_fl, n_fl, mode)   # huge step
            assert 0.0 <= c1 <= 1.0
            assert c1 >= c0 or c0 ** 3 > damage_max(n_fl, n_fl, mode)


def test_kernels_callable_from_a_parallel_numba_loop():
    """The contract: the solver calls these from inside prange with row views of (N, 6) arrays."""
    from numba import njit, prange

    from sph.fragmentation.eos import tillotson
    from sph.fragmentation.rheology import von_mises_factor

    @njit(parallel=True)
    def step(rho, u, S, cbrt_D, offsets, thresholds, count, mat, mode, out_sigma, out_rate):
        for i in prange(rho.shape[0]):
            P, cs = tillotson(rho[i], u[i], mat)
            s = S[i]
            f = von_mises_factor(s[0], s[1], s[2], s[3], s[4], s[5], mat[Y0], u[i], mat[U_MELT], True)
            D = cbrt_D[i] ** 3
            sig = damaged_stress(P, s[0], s[1], s[2], s[3], s[4], s[5], f, D)
            for c in range(6):
                out_sigma[i, c] = sig[c]
            eps = max_tensile_strain(out_sigma[i], mat[YOUNG], D)
            n_act = active_flaws(eps, offsets, thresholds, i)
            c_g = crack_speed(mat, rho[i], cs, D, 0)
            out_rate[i] = damage_rate(cbrt_D[i], n_act, count[i], eps, 50.0, c_g, mode)

    n = 64
    f = sample_flaws(n, V, K, M, 0)
    rho = np.full(n, 2690.0)                      # slightly stretched: tension
    u = np.zeros(n)
    S = np.zeros((n, 6))
    sig = np.empty((n, 6))
    rate = np.empty(n)
    step(rho, u, S, np.zeros(n), f.offsets, f.thresholds, f.count, MAT, dm.DEFAULT_MODE, sig, rate)
    P = -MAT[TIL_A] * (10.0 / 2700.0) + MAT[TIL_B] * (10.0 / 2700.0) ** 2
    assert np.allclose(sig[:, :3], -P) and np.all(sig[:, 3:] == 0.0)
    eps = -P / MAT[YOUNG]
    for i in range(n):
        n_act = np.sum(f.of(i) < eps)
        expected = n_act ** (1 / 3) * 0.4 * MAT[C_LONG] / 50.0 if n_act else 0.0
        assert rate[i] == pytest.approx(expected)
    assert np.any(rate > 0)


def test_max_principal_is_scale_free():
    """Tiny and huge stresses give the scaled eigenvalue (no p^3 underflow or overflow)."""
    import numpy as np

    from sph.fragmentation.damage import max_principal

    s = (3.0, -1.0, 0.5, 0.7, -0.2, 0.4)
    ref = np.linalg.eigvalsh(np.array([[s[0], s[3], s[4]], [s[3], s[1], s[5]], [s[4], s[5], s[2]]]))[-1]
    for scale in (1e-120, 1e-110, 1.0, 1e100):
        assert max_principal(*(scale * x for x in s)) == pytest.approx(scale * ref, rel=1e-12)


def test_damage_radius_factor_parses_multiples_of_h():
    from sph.fragmentation.config import Numerics

    assert [dm.damage_radius_factor(v) for v in ("volume", "h", "2h", "2.88h", " 3 h")] == \
        [0.0, 1.0, 2.0, 2.88, 3.0]
    for bad in ("", "2", "0h", "-1h", ".h", "e5h", "200h", "2hh", "H"):
        with pytest.raises(ValueError, match="numerics.damage_radius"):
            dm.damage_radius_factor(bad)
    with pytest.raises(ValueError, match="numerics.damage_radius"):
        Numerics(damage_radius="2x")
    assert Numerics(damage_radius="3h").damage_radius == "3h"
