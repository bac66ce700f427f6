"""Benchmark of the SPH fragmentation solver: cost and error.

    PYTHONPATH=src python benchmarks/bench_sph.py rate    [--sizes 10000 100000] [--repeat 3]
    PYTHONPATH=src python benchmarks/bench_sph.py fastmath
    PYTHONPATH=src python benchmarks/bench_sph.py scaling [--sizes 1000 3000 10000 30000 100000]
    PYTHONPATH=src python benchmarks/bench_sph.py sedov   [--sizes 3000 10000 30000]
    PYTHONPATH=src python benchmarks/bench_sph.py impact  [--n 10000] [--t-end 10] [--out /tmp/bench_sph_impact]
    PYTHONPATH=src python benchmarks/bench_sph.py loosen  [--n 10000] [--t-end 1]
    PYTHONPATH=src python benchmarks/bench_sph.py threads [--sizes 500 2000 5000]

rate: derivative evaluations on the 10 km impact scene (10 km basalt target, 1 km
  impactor, 5 km/s, 45 deg; evaluated after 20 steps, so stresses, damage and AV are
  live) at 1 and 2 numba threads: (a) with a new neighbour search at every evaluation
  (skin 0), (b) reusing a Verlet list (skin 0.1, the default); pair interactions/s
  (directed pairs: each pair counted from both sides, as OpenSPH counts them) and
  particle-steps/s of full predictor-corrector steps.
fastmath: the pair loop compiled without the fastmath flags against the default one:
  speed and the largest relative difference of the derivatives.
scaling: evaluation time per particle against N (2 threads).
sedov: Sedov-Taylor blast (gamma = 5/3, E = 1, rho = 1): shock radius (density peak)
  at R_exact = 0.4 and 0.7 against R = 1.15167 (E t^2/rho)^(1/5), wall time, steps.
impact: the full 10 km impact at N target particles to t_end (resumable: re-run the
  same command to continue; progress and summary in <out>.log): steps, what limits the
  step over time, energy error, damage.
loosen: the same impact to t_end at the default and at loosened step criteria (larger
  derivative factor and floors): steps, energy error, damage pattern.
threads: per-step wall time of the conservation test's two-sphere collision (D = 1 km,
  d = 0.5 km, 1 km/s, 30 deg; N target particles) with 1 and 2 numba threads, alternating in
  one process (the SERIAL_BELOW fallback switched off): what sph.fragmentation.integrator.SERIAL_BELOW rests on.
Timings on a shared machine are contended: the best of --repeat is printed.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numba
import numpy as np

from sph.fragmentation.config import FragmentationConfig, Numerics, Scene
from sph.fragmentation.runner import FragmentationRun, prepare
from sph.fragmentation.integrator import CRITERION_NAMES, Solver


def impact_solver(n, numerics=None, warm_steps=20):
    cfg = FragmentationConfig(scene=Scene(d_proj=1e3, n_target=n),
                              numerics=numerics or Numerics())
    state, flaws, _ = prepare(cfg)
    s = Solver(state, cfg.material, cfg.physics, cfg.numerics, flaws=flaws)
    for _ in range(warm_steps):
        s.step()
    return s


def best_of(f, repeat):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def cmd_rate(args):
    print("# derivative evaluation on the 10 km impact scene (after 20 steps)")
    print(f"{'N':>7} {'thr':>3} {'nb/part':>7} {'search+eval [s]':>15} {'pairs/s':>9} "
          f"{'eval, list reused [s]':>21} {'pairs/s':>9} {'step [s]':>8} {'part-steps/s':>12}")
    for n in args.sizes:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            s0 = impact_solver(n, Numerics(neighbour_skin=0.0))
            t_full = best_of(lambda: s0._evaluate(s0._a), args.repeat)
            pairs0 = s0.pair_count
            s1 = impact_solver(n)
            a = s1._a
            s1._build(a["x"], a["h"])

            def eval_reuse():
                s1._nb_x0 = a["x"].copy()  # keep the list valid: no rebuild
                s1._evaluate(a)
            t_reuse = best_of(eval_reuse, args.repeat)
            pairs1 = s1.pair_count
            t0 = time.perf_counter()
            r0 = s1.rebuilds
            k = 10
            for _ in range(k):
                s1.step()
            t_step = (time.perf_counter() - t0) / k
            print(f"{s0.n:7d} {threads:3d} {pairs0 / s0.n:7.1f} {t_full:15.3f} {pairs0 / t_full:9.3g} "
                  f"{t_reuse:21.3f} {pairs1 / t_reuse:9.3g} {t_step:8.3f} {s1.n / t_step:12.3g}"
                  f"   (list {pairs1 / s1.n:.1f}/particle, {s1.rebuilds - r0} rebuilds in {k} steps)")
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def cmd_fastmath(args):
    from sph.fragmentation import equations as eq

    plain = numba.njit(parallel=True, error_model="numpy")(eq.pair_loop.py_func)
    s = impact_solver(args.sizes[0] if args.sizes else 100_000)
    a, d = s._a, s._d
    s._evaluate(a)
    ref = {k: d[k].copy() for k in ("acc", "du", "drho", "dS")}
    num = s.numerics
    off, idx = s._nb

    def run(f):
        f(a["x"], a["v"], a["m"], a["rho"], a["h"], s._cs, a["u"], s._P, a["S"], s._sigma, off,
          idx, s.mat, True, num.rotation_terms, num.strain_rate_correction, num.av_alpha,
          num.av_beta, num.av_epsilon, num.av_conductivity, a["body"], s._active,
          num.sum_only_undamaged, num.corrected_stress_work, d["drho"], d["dh"], d["du"],
          d["dS"], d["acc"], s._mu_max)
    run(plain)
    out = {k: d[k].copy() for k in ref}
    t_plain = best_of(lambda: run(plain), args.repeat)
    t_fast = best_of(lambda: run(eq.pair_loop), args.repeat)
    print(f"# pair loop at N = {s.n}, {numba.get_num_threads()} threads, {off[-1]} pairs")
    print(f"fastmath (reassoc, contract, nsz, arcp): {t_fast:.3f} s = {off[-1] / t_fast:.3g} pairs/s")
    print(f"no fastmath:                             {t_plain:.3f} s = {off[-1] / t_plain:.3g} pairs/s")
    for k in ref:
        scale = np.abs(ref[k]).max()
        diff = np.abs(out[k] - ref[k]).max() / scale if scale > 0 else 0.0
        print(f"  max |difference| / max |value| of {k:5s}: {diff:.2e}")


def cmd_scaling(args):
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    print("# evaluation (list reused) and neighbour search against N, 2 threads")
    print(f"{'N':>7} {'eval [s]':>9} {'us/particle':>11} {'search [s]':>10} {'us/particle':>11}")
    for n in args.sizes:
        s = impact_solver(n, warm_steps=5)
        a = s._a
        s._build(a["x"], a["h"])

        def ev():
            s._nb_x0 = a["x"].copy()
            s._evaluate(a)
        t_e = best_of(ev, args.repeat)
        t_s = best_of(lambda: s._build(a["x"], a["h"]), args.repeat)
        print(f"{s.n:7d} {t_e:9.4f} {1e6 * t_e / s.n:11.2f} {t_s:10.4f} {1e6 * t_s / s.n:11.2f}")


def cmd_sedov(args):
    sys.path.insert(0, "tests")
    from test_sph_solver_sedov import sedov_run

    print("# Sedov-Taylor blast, gamma = 5/3, artificial conductivity alpha_u = 1")
    print(f"{'N':>7} {'R(0.4)':>8} {'err':>7} {'R(0.7)':>8} {'err':>7} {'steps':>6} {'wall [s]':>8}")
    for n in args.sizes:
        t0 = time.perf_counter()
        res, s = sedov_run(n)
        wall = time.perf_counter() - t0
        (R1e, R1), (R2e, R2) = res
        print(f"{s.n:7d} {R1:8.4f} {R1 / R1e - 1:+7.3f} {R2:8.4f} {R2 / R2e - 1:+7.3f} "
              f"{s.step_count:6d} {wall:8.1f}")


def report(run, label, summary=True):
    s = run.solver
    H = s.history
    crit = H["criterion"][1:]
    t = H["t"][1:]
    dts = H["dt"][1:]
    E = H["kinetic_energy"] + H["internal_energy"]
    print(f"## {label}")
    if summary:
        print(run.summary())
    edges = [0.0, 0.01, 0.1, 0.3, 1.0, 3.0, 10.0, np.inf]
    print(f"{'t from':>7} {'to':>6} {'steps':>7} {'median dt':>10}  limiting criteria")
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (t > lo) & (t <= hi)
        if not sel.any():
            continue
        names = ", ".join(f"{CRITERION_NAMES[c]} {np.mean(crit[sel] == c):.0%}"
                          for c in np.unique(crit[sel]))
        print(f"{lo:7.2f} {min(hi, t[-1]):6.2f} {sel.sum():7d} {np.median(dts[sel]):10.2e}  {names}")
    print(f"max |energy error| {np.abs(E - E[0]).max() / E[0]:.2e}, final {(E[-1] - E[0]) / E[0]:+.2e}")


def damage_profile(state):
    contact = 5e3 * np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0])
    tgt = state.body == 0
    d = np.linalg.norm(state.x[tgt] - contact, axis=1)
    D = state.damage[tgt]
    out = []
    for lo in range(0, 10, 2):
        sel = (d >= lo * 1e3) & (d < (lo + 2) * 1e3)
        out.append(f"{lo}-{lo + 2} km: {D[sel].mean():.3f}" if sel.any() else f"{lo}-{lo + 2} km: -")
    return "mean D by distance from the impact point: " + ", ".join(out)


def cmd_impact(args):
    cfg = FragmentationConfig(scene=Scene(d_proj=1e3, n_target=args.n), t_handoff=args.t_end,
                              output_times=tuple(t for t in (0.1, 1.0, 3.0) if t < args.t_end),
                              checkpoint_interval=120.0)
    path = f"{args.out}.h5"
    run = FragmentationRun(cfg, snapshot_path=path, resume=True)
    if run.resumed_from:
        print(f"resuming from {run.resumed_from} at t = {run.solver.t:.4g} s", flush=True)
    state = run.run(progress=True)
    report(run, f"10 km impact, N = {run.solver.n}, to t = {args.t_end} s", summary=False)
    print(damage_profile(state))


def cmd_loosen(args):
    variants = [("default criteria", Numerics()),
                ("loosened (k = 0.5, floors x10)", Numerics(derivative_factor=0.5, energy_floor=1e5,
                                                            stress_floor=1e8, damage_floor=1.0)),
                ("Courant only", Numerics(criteria=("courant",)))]
    for label, num in variants:
        cfg = FragmentationConfig(scene=Scene(d_proj=1e3, n_target=args.n), t_handoff=args.t_end,
                                  numerics=num)
        run = FragmentationRun(cfg)
        try:
            state = run.run(progress=False)
        except Exception as exc:  # a diverging variant is a result too
            print(f"## {label}: stopped: {exc}")
            continue
        report(run, label)
        print(damage_profile(state))


def cmd_threads(args):
    import sph.fragmentation.integrator as integrator

    integrator.SERIAL_BELOW = 0
    print(f"{'N':>6s} {'1 thread min / median [ms]':>28s} {'2 threads min / median [ms]':>28s}")
    for n in args.sizes:
        cfg = FragmentationConfig(scene=Scene(D_pb=1000.0, d_proj=500.0, v_imp=1000.0, phi=30.0, n_target=n,
                                              n_impactor=max(150, n // 10)))
        state, flaws, _ = prepare(cfg)
        s = integrator.Solver(state, cfg.material, cfg.physics, cfg.numerics, flaws=flaws)
        for _ in range(5):
            s.step()
        times = {1: [], 2: []}
        for _ in range(max(args.repeat, 8)):
            for th in (1, 2):
                numba.set_num_threads(th)
                t0 = time.perf_counter()
                for _ in range(10):
                    s.step()
                times[th].append((time.perf_counter() - t0) / 10 * 1e3)
        numba.set_num_threads(2)
        print(f"{s.n:6d} {min(times[1]):13.2f} / {np.median(times[1]):8.2f} {min(times[2]):14.2f} / "
              f"{np.median(times[2]):8.2f}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("what", choices=("rate", "fastmath", "scaling", "sedov", "impact", "loosen", "threads"))
    p.add_argument("--sizes", type=int, nargs="+")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--n", type=int, default=10_000)
    p.add_argument("--t-end", type=float, default=10.0)
    p.add_argument("--out", default="/tmp/bench_sph_impact")
    args = p.parse_args(argv)
    defaults = {"rate": [10_000, 100_000], "fastmath": [100_000],
                "scaling": [1000, 3000, 10_000, 30_000, 100_000], "sedov": [3000, 10_000, 30_000],
                "threads": [500, 2000, 5000]}
    if args.sizes is None:
        args.sizes = defaults.get(args.what, [])
    if args.what == "loosen" and "--t-end" not in (argv or sys.argv):
        args.t_end = 1.0
    {"rate": cmd_rate, "fastmath": cmd_fastmath, "scaling": cmd_scaling, "sedov": cmd_sedov,
     "impact": cmd_impact, "loosen": cmd_loosen, "threads": cmd_threads}[args.what](args)


if __name__ == "__main__":
    main()
