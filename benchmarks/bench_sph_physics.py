"""Benchmark of the material-physics kernels of the fragmentation phase.

    PYTHONPATH=src python benchmarks/bench_sph_physics.py [--n-eos 1000000] [--repeat 5]

Prints, for each kernel, the cost (best of --repeat) and the error against an
independent answer:
- Tillotson EOS (sph.fragmentation.eos.compute_pressure) on N particles spread over all branches, at
  1 and 2 numba threads: evaluations/s, and the largest relative difference of P from a
  plain-numpy evaluation of the Tillotson formulae;
- damage kernels (tensile strain + active-flaw search + rate) per particle, 1 and 2 threads;
- flaw sampling (sph.fragmentation.damage.sample_flaws) at N = 1e4, 1e5, 1e6: wall time, flaws per
  particle, and the relative deviation of the total from the expectation N H_N.
"""
from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np
from numba import njit, prange

from sph.fragmentation.damage import (DEFAULT_MODE, active_flaws, damage_rate, max_tensile_strain,
                        sample_flaws)
from sph.fragmentation.eos import compute_pressure
from sph.fragmentation.materials import C_LONG, CS_MIN, YOUNG, basalt


def numpy_tillotson(rho, u, m):
    """Independent, vectorised Tillotson pressure (Melosh 1989 notation)."""
    eta = rho / m.density
    mu = eta - 1.0
    omega = u / (m.sublimation_energy * eta**2) + 1.0
    a, b = m.tillotson_a, m.tillotson_b
    A, B = m.bulk_modulus, m.tillotson_B
    pc = (a + b / omega) * rho * u + A * mu + B * mu**2
    nu = 1.0 / eta - 1.0
    pe = a * rho * u + (b * rho * u / omega + A * mu * np.exp(-m.tillotson_beta * nu)) \
        * np.exp(-m.tillotson_alpha * nu**2)
    w = (u - m.incipient_vaporization) / (m.complete_vaporization - m.incipient_vaporization)
    ph = w * pe + (1.0 - w) * pc
    cold = (rho >= m.density) | (u <= m.incipient_vaporization)
    hot = ~cold & (u >= m.complete_vaporization)
    return np.where(cold, pc, np.where(hot, pe, ph))


@njit(parallel=True, cache=True)
def damage_kernels(sigma, cbrt_D, offsets, thresholds, count, E, c_g, R_s, mode, out):
    for i in prange(sigma.shape[0]):
        D = cbrt_D[i] ** 3
        eps = max_tensile_strain(sigma[i], E, D)
        n_act = active_flaws(eps, offsets, thresholds, i)
        out[i] = damage_rate(cbrt_D[i], n_act, count[i], eps, R_s, c_g, mode)


def best(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def harmonic(n):
    return math.log(n) + 0.5772156649015329 + 1 / (2 * n) - 1 / (12 * n * n)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-eos", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    mat = basalt()
    arr = mat.as_array()
    n = args.n_eos
    rng = np.random.default_rng(0)
    rho = rng.uniform(1000.0, 4000.0, n)
    u = rng.uniform(0.0, 3e7, n)
    P = np.empty(n)
    cs = np.empty(n)
    compute_pressure(rho[:10], u[:10], arr, P[:10], cs[:10])   # compile
    max_threads = numba.config.NUMBA_NUM_THREADS
    print(f"machine: {max_threads} numba threads available; numba {numba.__version__}")
    print(f"\nTillotson EOS, N = {n:.0e} (rho in [1000, 4000] kg/m^3, u in [0, 3e7] J/kg)")
    for threads in sorted({1, min(2, max_threads)}):
        numba.set_num_threads(threads)
        t = best(lambda: compute_pressure(rho, u, arr, P, cs), args.repeat)
        print(f"  {threads} thread(s): {t * 1e3:8.2f} ms  = {n / t:.3e} evaluations/s")
    ref = numpy_tillotson(rho, u, mat)
    err = np.max(np.abs(P - ref) / np.maximum(np.abs(ref), mat.bulk_modulus * 1e-6))
    print(f"  error: max |P - P_numpy| / max(|P_numpy|, 1e-6 A) = {err:.2e}; "
          f"cs finite and >= floor: {bool(np.all(np.isfinite(cs)) and cs.min() >= arr[CS_MIN] * (1 - 1e-15))}")

    print("\nFlaw sampling (sample_flaws, 10 km basalt target)")
    V = 4.0 / 3.0 * math.pi * 5000.0**3
    sample_flaws(100, V, mat.weibull_k, mat.weibull_m, 0)   # compile
    flaws = None
    for n_p in (10_000, 100_000, 1_000_000):
        rep = args.repeat if n_p < 1_000_000 else max(2, args.repeat // 2)
        holder = {}
        t = best(lambda: holder.__setitem__("f", sample_flaws(n_p, V, mat.weibull_k, mat.weibull_m, 1)), rep)
        f = holder["f"]
        expected = n_p * harmonic(n_p)
        sd = math.pi * n_p / math.sqrt(6)
        print(f"  N = {n_p:8d}: {t:7.3f} s, {f.total:9d} flaws ({f.total / n_p:.2f} per particle); "
              f"(total - N H_N) / N H_N = {(f.total - expected) / expected:+.3%} "
              f"({(f.total - expected) / sd:+.2f} s.d.); min count {f.count.min()}")
        if n_p == 100_000:
            flaws = f

    print("\nDamage kernels (tensile strain + flaw search + rate), N = 1e5, all particles in tension")
    n_p = flaws.n_particles
    sigma = np.zeros((n_p, 6))
    sigma[:, 0] = rng.uniform(0.0, 2e6, n_p)      # eps up to ~4e-5: a few flaws active
    sigma[:, 3] = rng.uniform(-5e5, 5e5, n_p)
    cbrt_D = rng.uniform(0.0, 0.5, n_p)
    out = np.empty(n_p)
    args_k = (sigma, cbrt_D, flaws.offsets, flaws.thresholds, flaws.count, arr[YOUNG],
              0.4 * arr[C_LONG], 50.0, DEFAULT_MODE, out)
    damage_kernels(*args_k)
    for threads in sorted({1, min(2, max_threads)}):
        numba.set_num_threads(threads)
        t = best(lambda: damage_kernels(*args_k), args.repeat)
        print(f"  {threads} thread(s): {t * 1e3:8.2f} ms  = {n_p / t:.3e} particles/s")
    # error: recompute 2000 particles in plain numpy
    idx = rng.choice(n_p, 2000, replace=False)
    worst = 0.0
    for i in idx:
        s = sigma[i]
        full = np.array([[s[0], s[3], s[4]], [s[3], s[1], s[5]], [s[4], s[5], s[2]]])
        D = cbrt_D[i] ** 3
        eps = max(np.linalg.eigvalsh(full).max(), 0.0) / ((1 - D) * arr[YOUNG])
        n_act = int(np.sum(flaws.of(i) < eps))
        cap = n_act / flaws.count[i]
        r = 0.0 if (n_act == 0 or D >= cap) else n_act ** (1 / 3) * 0.4 * arr[C_LONG] / 50.0
        worst = max(worst, abs(out[i] - r) / max(r, 1e-30) if r else abs(out[i]))
    print(f"  error: max relative difference from a numpy recomputation (2000 particles) = {worst:.2e}")


if __name__ == "__main__":
    main()
