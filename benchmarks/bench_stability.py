"""Numerical stability on hard cases (issue 12): the figures of docs/performance.md, section
"Numerical stability on hard cases". No timings.

collisional: the extreme inputs of tests/test_collisional_extremes.py (``CASES``: SFDs far from
Dohnanyi's, empty bins, a lone 500 km body, P_i = 1e-16 km^-2 yr^-1, Poisson draws at expected
counts <= 1e-6), each run for ``--seeds`` seeds to ``--t-end``, and a swarm too dense for the
default dt_min (slope -6, 1.5e20 one-metre bodies; 1 Myr with dt_min = 1e-7 yr); per case the steps and rejected
steps (range over the seeds), the worst per-step relative mass error, the worst closure of the
booked budget at the outputs, the smallest non-zero count and the smallest step, the worst
accepted net loss of a bin, and the fraction of the initial mass lost below the grid (mean).
Every invariant the test asserts is asserted here too.

sph-divergence: the forced divergences of tests/test_sph_solver_divergence.py in the tiny impact
(500 target particles): a NaN in one particle's predicted position and an acceleration of 1e30
m/s^2 in the 4th step, a runaway step (dt_min above the Courant step); per case the step that
stopped, the time, particle, quantity and criterion of the diagnosis, and the checkpoint read back.

invert-hard: the inversion of families with few members above completeness (--trials families
drawn from ten Durda et al. 2007 runs scaled by f = 10^U(-0.7, 0.3), completeness where the model
expects 4 members; the whole library fitted, 60 bootstrap replicates, 68 %): coverage and median
width of the bootstrap interval alone and of the reported (widened) one, for <= 5 and > 5 members;
and a cratering family (sevecek2017, D_pb = 40 km, Q_eff/Q*_D = 0.1) against the Durda runs whose
largest remnant holds < 50 % of the target (its largest member lies above every run).

tensile: the spinning elastic sphere of tests/test_sph_tensile.py (1000 particles, 1500 m/s at the
equator, about 1 GPa of tension inside) with the artificial stress epsilon = 0, 0.03, 0.1, 0.3:
paired fraction (nearest neighbour < 0.5 lattice spacings), smallest neighbour distance, mean core
pressure and energy error at t = 2, 4, 6 s; and the period of the breathing mode of a free sphere
against Lamb's analytic value for the same epsilons.

tiny-projectile: the paper's smallest projectile (d = 293 m, 5 km/s, 45 deg) on the 10 km target of
--n-target particles, to 0.5 s, with scene.n_impactor = 10, 30, 100, 300, 1000: the built impactor
count, its particle mass over the target's, the damaged target mass fraction, the target's
momentum along the impact over the projectile's, and the energy partition (diagnostics).

hard-impacts: the supercatastrophic impact (d = 1.848 km at 7 km/s, 45 deg, on 10 km of --n-target
particles, to --t-handoff, then the hand-off, the fast reaccumulation and the catalog): SPH steps,
energy error, largest h over the initial largest, NaN check, whether a largest remnant exists,
the largest body's mass fraction, fragments, wall time per stage. Grazing impacts (d = 1.848 km at
5 km/s, phi = 75, 80, 85 deg, --grazing-n target particles, 1000 impactor particles, to 1 s) with
both placements of the impactor: the geometric and the run's miss (tests/test_sph_hard_impacts.py,
``grazing_figures``), energy error, largest h.

grazing-catalog: the grazing impacts at 75, 80, 85 deg with placement "impact_parameter" through
the whole pipeline (t_handoff 2 s, fast N-body preset; tests/test_sph_hard_impacts.py,
``grazing_catalog``) for each of --n-target: M_lr/M_tot, M_lf/M_tot, the impactor's mass in the
largest remnant, fragments, Q_eff/Q*_D and Eq. (23) there, and the run's own coupling (Q/Q*_D times
the impactor's kinetic energy lost) and Eq. (23) there.

cratering-energy: the small, slow cratering impact of the paper's Appendix B (D = 1 km, d = 22 m of
100 particles, 3 km/s, 45 deg; tests/test_sph_cratering_energy.py) on --n-target particles to
--t-end, with the default step criteria (C = 1, k = 0.2) and tighter ones (C = 0.5, k = 0.1 and
C = 0.25, k = 0.05; --levels says how many; the solver has no other integrator): the relative energy
error at five times,
its largest value, the steps, what limited them and the wall time.

cavity: the Nakamura & Fujiwara experiment of the paper's Appendix C (6 cm basalt target, 3.2 km/s,
30 deg; the 0.7 cm nylon sphere as a basalt sphere of its mass; tests/test_sph_cavity_waves.py) on
--n-target particles to 200 us, with the default numerics, the damage cap 1 - D >= 1e-12, a doubled
artificial viscosity (alpha 3, beta 6) and Price's conductivity alpha_u = 1: at 25, 50, 100, 150
and 200 us the energy error, the undamaged fraction of the target, the rms pressure of its
undamaged particles and the mean damage; steps and wall time.

    PYTHONPATH=src:tests python benchmarks/bench_stability.py collisional [--t-end "4 Gyr"] [--seeds 1 2 3 4 5]
    PYTHONPATH=src:tests python benchmarks/bench_stability.py sph-divergence [--out DIR]
    PYTHONPATH=src:tests python benchmarks/bench_stability.py invert-hard [--trials 40] [--data ../shared/data]
    PYTHONPATH=src:tests python benchmarks/bench_stability.py tensile
    PYTHONPATH=src:tests python benchmarks/bench_stability.py tiny-projectile [--n-target 2000]
    PYTHONPATH=src:tests python benchmarks/bench_stability.py cratering-energy [--n-target 3000] [--t-end 2] [--levels 3]
    PYTHONPATH=src:tests python benchmarks/bench_stability.py cavity [--n-target 2000]
    PYTHONPATH=src:tests python benchmarks/bench_stability.py hard-impacts [--n-target 2000] [--grazing-n 1000 4000]
    PYTHONPATH=src:tests python benchmarks/bench_stability.py grazing-catalog [--n-target 1000 4000]
"""
from __future__ import annotations

import argparse
import copy

import numpy as np

import collisional
from collisional.config import load_config
from test_collisional_extremes import CASES, _config, _one, _power_law, figures


def collisional_cases(args):
    print(f"t_end {args.t_end}, seeds {args.seeds}")
    print("| case | steps | rejected | worst step mass error | budget closure | smallest count | smallest dt [yr] "
          "| worst net loss | lost below grid |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, cfg in CASES.items():
        cfg = copy.deepcopy(cfg)
        cfg["run"]["t_end"] = args.t_end
        cfg["run"]["output_every"] = args.output_every
        rc = load_config(cfg)
        run = collisional.evolve(rc, seeds=args.seeds, progress=False)
        fs = [figures(_one(run, s), rc.spec) for s in run.seeds]
        lost = np.mean([run.mass_flows(s)["below_grid"][-1].sum() / run.mass[s][0].sum() for s in run.seeds])
        steps = [f["steps"] for f in fs]
        rej = [f["rejected"] for f in fs]
        print(f"| {name} | {min(steps)}-{max(steps)} | {min(rej)}-{max(rej)} | {max(f['mass_error'] for f in fs):.2g} "
              f"| {max(f['closure'] for f in fs):.2g} | {min(f['min_count'] for f in fs):g} "
              f"| {min(f['min_dt_yr'] for f in fs):.3g} | {max(f['worst_loss'] for f in fs):.3g} | {lost:.3g} |")
    # a swarm too dense for the default dt_min (test_a_swarm_too_dense_...): 1 Myr, dt_min 1e-7 yr
    cfg = _config(_power_law(-6.0, 1e20), t_end="1 Myr", numerics={"dt_min": "1e-7 yr"})
    cfg["run"]["output_every"] = "0.5 Myr"
    rc = load_config(cfg)
    run = collisional.evolve(rc, seeds=args.seeds, progress=False)
    for s in run.seeds:
        f = figures(_one(run, s), rc.spec)
        print(f"| slope -6, 1.5e20 one-metre bodies, 1 Myr, dt_min 1e-7 yr, seed {s} | {f['steps']} | {f['rejected']} "
              f"| {f['mass_error']:.2g} | {f['closure']:.2g} | {f['min_count']:g} | {f['min_dt_yr']:.3g} "
              f"| {f['worst_loss']:.3g} | {run.mass_flows(s)['below_grid'][-1].sum() / run.mass[s][0].sum():.3g} |")


def sph_divergence(args):
    from pathlib import Path

    from sph.fragmentation.config import Numerics
    from sph.fragmentation.runner import FragmentationRun
    from sph.fragmentation.integrator import SimulationError
    from sph.fragmentation.snapshots import read_snapshot
    from test_sph_solver_divergence import Inject, _config

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cases = {"NaN position, step 4": (_config(), [Inject("nan")]), "1e30 m/s^2, step 4": (_config(), [Inject("kick")]),
             "dt_min 0.05 s": (_config(numerics=Numerics(dt_min=0.05, dt_max=0.1), output_times=()), [])}
    print("| case | steps accepted | t [s] | particle | quantity | criterion | checkpoint t [s], finite |")
    print("|---|---|---|---|---|---|---|")
    for name, (cfg, hooks) in cases.items():
        path = out / (name.split(",")[0].replace(" ", "_").replace("/", "") + ".h5")
        for f in out.glob(path.stem + "*"):
            if f.is_file():
                f.unlink()
        r = FragmentationRun(cfg, snapshot_path=path, accelerations=hooks)
        try:
            r.run(progress=False)
            raise AssertionError(f"{name}: the run did not stop")
        except SimulationError as e:
            ck = path.with_name(f"{path.stem}.checkpoint.h5")
            back = read_snapshot(ck) if ck.is_file() else None
            ok = back is not None and all(np.all(np.isfinite(a)) for a in (back.state.x, back.state.v, back.state.u))
            cell = f"{back.time:.4g}, {ok}" if back is not None else "none"
            print(f"| {name} | {r.solver.step_count} | {e.t:.4g} | {e.particle} | {e.quantity} | {e.criterion} | {cell} |")
            print(f"|   | {e} |||||")


def invert_hard(args):
    from pathlib import Path

    from collisional import invert
    from collisional.family import relation_family, scaled_family
    from collisional.family_data import load_sfd_library

    lib = load_sfd_library(Path(args.data) / "durda2007_sfd")
    names = ["Basalt_3_45_1.4", "Basalt_4_30_1.8", "Basalt_5_45_1.8", "Basalt_6_60_2.2", "Basalt_7_15_1.0",
             "Basalt_5_15_2.6", "Basalt_4_60_1.0", "Basalt_6_30_1.4", "Basalt_3_60_2.2", "Basalt_7_45_1.4"]
    rng = np.random.default_rng(11)
    rows = []
    for k in range(args.trials):
        fam = scaled_family(lib[names[k % len(names)]], 10 ** rng.uniform(-0.7, 0.3))
        c = max(float(10 ** np.interp(np.log10(4.0), np.log10(fam.sfd.number), np.log10(fam.sfd.diameter))),
                1.2 * fam.curve.resolved_min)
        members = fam.sample(rng, c)
        n = int(np.sum(members >= c))
        if n < 3:
            continue
        for method in ("scaling", "poisson"):
            res = invert(members, lib, c, method=method, n_bootstrap=60, seed=k)
            (blo, bhi), (lo, hi) = res.bootstrap_interval, res.interval
            rows.append((method, n, blo <= fam.d_pb <= bhi, bhi / blo - 1, lo <= fam.d_pb <= hi, hi / lo - 1,
                         bool(res.warnings)))
    print(f"few members: {len(rows) // 2} families (3-{max(r[1] for r in rows)} members above completeness)")
    print(f"{'method':<8} {'members':<8} {'n':>3} {'boot cov':>9} {'boot width':>11} {'cov':>6} {'width':>7} {'warned':>7}")
    for method in ("scaling", "poisson"):
        for label, keep in (("<= 5", lambda r: r[1] <= 5), ("> 5", lambda r: r[1] > 5)):
            a = np.array([r[2:] for r in rows if r[0] == method and keep(r)], dtype=float)
            if a.size:
                print(f"{method:<8} {label:<8} {len(a):>3} {a[:, 0].mean():>9.2f} {np.median(a[:, 1]):>11.3f} "
                      f"{a[:, 2].mean():>6.2f} {np.median(a[:, 3]):>7.3f} {a[:, 4].mean():>7.2f}")
    fam = relation_family("sevecek2017", 40e3, 5e3, phi=45.0, x=0.1)
    members = fam.sample(np.random.default_rng(2), 1e3)
    small = lib.select([r.name for r in lib if (r.sfd.diameter[0] / r.d_target) ** 3 < 0.5])
    print(f"\ncratering family: D_pb = 40 km, largest member {members.max() / 1e3:.2f} km, {members.size} members "
          f">= 1 km; library: {len(small)} runs with M_lr/M_target < 0.5, and all {len(lib)}")
    for label, library in (("M_lr < 0.5", small), ("all runs", lib)):
        for method in ("scaling", "poisson"):
            res = invert(members, library, 1e3, method=method, n_bootstrap=60)
            print(f"  {label:<11} {method:<8} D_pb = {res.d_pb / 1e3:.2f} km, bootstrap [{res.bootstrap_interval[0] / 1e3:.2f}, "
                  f"{res.bootstrap_interval[1] / 1e3:.2f}], reported [{res.interval[0] / 1e3:.2f}, {res.interval[1] / 1e3:.2f}] "
                  f"({res.interval_method}); {len(res.warnings)} warning(s)")


def tensile(args):
    import dataclasses
    import math

    from scipy import optimize

    from sph.fragmentation.config import Numerics, Physics
    from sph.handoff.diagnostics import pairing
    from sph.fragmentation.initial import hcp_sphere, lattice_body
    from sph.fragmentation.integrator import Solver
    from sph.fragmentation.materials import basalt
    from test_sph_tensile import _breathing_period

    R = 1000.0
    print("spinning elastic sphere, 1500 m/s at the equator:")
    print(f"{'epsilon':>7} {'t [s]':>5} {'paired':>7} {'min nn/a':>8} {'P core [GPa]':>12} {'energy err':>10}")
    for eps in (0.0, 0.03, 0.1, 0.3):
        mat = dataclasses.replace(basalt(), elasticity_limit=1e13)
        s = lattice_body(1000, 2 * R, mat.density, 1.2)
        _, a = hcp_sphere(1000, R)
        s.x[:] += np.random.default_rng(1).normal(0.0, 0.01 * a, s.x.shape)
        s.v[:, 0] = -1.5 * s.x[:, 1]
        s.v[:, 1] = 1.5 * s.x[:, 0]
        solver = Solver(s, mat, Physics(fracture=False), Numerics(artificial_stress=eps))
        for t in (2.0, 4.0, 6.0):
            solver.run(t)
            st = solver.state()
            p = pairing(st)
            core = np.linalg.norm(st.x - st.x.mean(0), axis=1) < 0.5 * R
            de = (solver.total_energy() - solver.energy0) / abs(solver.energy0)
            print(f"{eps:>7g} {t:>5g} {p['fraction']:>7.3f} {p['min_ratio']:>8.3f} {st.p[core].mean() / 1e9:>12.2f} "
                  f"{de:>10.1e}")
    mat = basalt()
    k = mat.longitudinal_sound_speed ** 2 * mat.density / mat.shear_modulus
    xi = optimize.brentq(lambda x: x / math.tan(x) - (1.0 - k * x * x / 4.0), 0.5, 3.1)
    exact = 2 * math.pi * R / (xi * mat.longitudinal_sound_speed)
    print(f"breathing mode of a free sphere (1000 particles, 50 m/s): Lamb's period {exact:.4f} s")
    for eps in (0.0, 0.03, 0.1, 0.3):
        period = _breathing_period(eps)
        print(f"  epsilon {eps:g}: period {period:.4f} s ({100 * (period / exact - 1):+.1f} %)")


def tiny_projectile(args):
    import warnings

    from sph.fragmentation.config import FragmentationConfig, Scene
    from sph.handoff.diagnostics import energy_partition
    from sph.fragmentation.runner import run
    from sph.fragmentation.state import TARGET

    print(f"d = 293 m at 5 km/s, 45 deg, on 10 km of {args.n_target} particles, t = 0.5 s")
    print(f"{'asked':>5} {'built':>5} {'m_i/m_t':>8} {'damaged':>8} {'p_target/p_imp':>14} {'target KE':>9} "
          f"{'target u':>8} {'imp. KE':>8} {'imp. u':>7} {'energy':>7}")
    for n in (10, 30, 100, 300, 1000):
        cfg = FragmentationConfig(scene=Scene(d_proj=293.0, n_target=args.n_target, n_impactor=n), t_handoff=0.5,
                                  seed=1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the few-particle warning: that is the point here
            st = run(cfg, progress=False)
        tg = st.body == TARGET
        ep = energy_partition(st, 5e3)
        p = -np.sum(st.m[tg] * st.v[tg, 0]) / (st.m[~tg].sum() * 5e3)
        damaged = np.sum(st.m[tg] * st.damage[tg]) / st.m[tg].sum()
        print(f"{n:>5} {int(np.count_nonzero(~tg)):>5} {st.m[~tg][0] / st.m[tg][0]:>8.2e} {damaged:>8.4f} {p:>14.3f} "
              f"{ep['target_ke']:>9.4f} {ep['target_u']:>8.4f} {ep['impactor_ke']:>8.4f} {ep['impactor_u']:>7.4f} "
              f"{ep['total']:>7.4f}")


def hard_impacts(args):
    import tempfile
    import time
    import warnings
    from pathlib import Path

    from sph.fragmentation.config import FragmentationConfig, Scene
    from sph.fragmentation.runner import FragmentationRun, prepare
    from sph.pipeline import ImpactConfig, fast_reaccumulation, run_impact
    from sph.fragmentation.snapshots import read_snapshot
    from test_sph_hard_impacts import grazing_figures, run_checks

    frag = FragmentationConfig(scene=Scene(d_proj=1848.0, v_imp=7e3, phi=45.0, n_target=args.n_target),
                               t_handoff=args.t_handoff, seed=1)
    with tempfile.TemporaryDirectory(prefix="bench_hard_") as d:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run = run_impact(ImpactConfig(fragmentation=frag, reaccumulation=fast_reaccumulation()), d,
                             progress=False, log=lambda m: None)
        snap = read_snapshot(Path(d) / "impact.h5")
    st, H = snap.state, snap.diagnostics
    E = np.asarray(H["kinetic_energy"]) + np.asarray(H["internal_energy"])
    st0, _, _ = prepare(frag)
    finite = all(np.all(np.isfinite(a)) for a in (st.x, st.v, st.rho, st.u, st.h, st.S, st.damage))
    cat = run.catalog
    print(f"supercatastrophic: d = 1.848 km, 7 km/s, 45 deg, {st.n} particles, t_handoff {args.t_handoff:g} s: "
          f"{len(E) - 1} steps, energy error {np.abs(E - E[0]).max() / E[0]:.2e}, h_max/h0_max "
          f"{st.h.max() / st0.h.max():.2f}, finite {finite}, fully damaged target "
          f"{(st.damage[st.body == 0] > 0.99).mean():.3f}")
    print(f"  catalog: largest remnant exists {cat.largest_remnant_exists}, largest body {cat.mass[0] / cat.total_mass:.4f} "
          f"M_tot, second {cat.mass[1] / cat.total_mass:.4f}, {cat.n_fragments} fragments, vapour "
          f"{cat.vapour_mass / cat.total_mass:.3f}; wall " + ", ".join(f"{k} {v:.0f} s" for k, v in run.timings.items()))
    print("grazing: d = 1.848 km at 5 km/s, 1000 impactor particles, t = 1 s")
    print(f"{'N_t':>5} {'placement':>16} {'phi':>4} {'phi_b':>6} {'area':>7} {'geometric':>9} {'decel.':>7} "
          f"{'reach':>6} {'KE lost':>7} {'dE/E':>8} {'h/h0':>5} {'steps':>6} {'wall s':>6}")
    for n in args.grazing_n:
        for placement in ("impact_parameter", "line_of_centres"):
            for phi in (75.0, 80.0, 85.0):
                cfg = FragmentationConfig(scene=Scene(d_proj=1848.0, v_imp=5e3, phi=phi, n_target=n, n_impactor=1000,
                                                      placement=placement), t_handoff=1.0, seed=1)
                t0 = time.perf_counter()
                r = FragmentationRun(cfg)
                start = r.solver.state()
                end = r.run(progress=False)
                c, f = run_checks(r), grazing_figures(start, end, 5e3)
                print(f"{n:>5} {placement:>16} {phi:>4g} {f['phi_b']:>6.2f} {f['area']:>7.4f} {f['geometric']:>9.4f} "
                      f"{f['decelerated']:>7.3f} {f['reach']:>6.3f} {f['ke_lost']:>7.4f} {c['energy_error']:>8.1e} "
                      f"{c['h_max'] / start.h.max():>5.2f} {c['steps']:>6} {time.perf_counter() - t0:>6.0f}", flush=True)
            if n != args.grazing_n[0]:
                break


def cratering_energy(args):
    import time

    from sph.fragmentation.config import Numerics
    from sph.fragmentation.integrator import CRITERION_NAMES
    from test_sph_cratering_energy import cratering

    times = np.linspace(0.0, args.t_end, 6)[1:]
    print(f"D = 1 km, d = 22 m (100 particles), 3 km/s, 45 deg, {args.n_target} target particles, to {args.t_end:g} s")
    print("| criteria | steps | wall [s] | " + " | ".join(f"dE/E0 at {t:g} s" for t in times) + " | max abs | step limits |")
    print("|---" * (len(times) + 5) + "|")
    levels = (("C = 1, k = 0.2 (default)", Numerics()),
              ("C = 0.5, k = 0.1", Numerics(courant=0.5, derivative_factor=0.1)),
              ("C = 0.25, k = 0.05", Numerics(courant=0.25, derivative_factor=0.05)))
    for label, num in levels[:args.levels]:
        t0 = time.perf_counter()
        s, t, e = cratering(num, args.n_target, args.t_end)
        wall = time.perf_counter() - t0
        at = [e[max(np.searchsorted(t, x, side="right") - 1, 0)] for x in times]
        crit = np.bincount(s.history["criterion"][1:], minlength=len(CRITERION_NAMES)) / (len(t) - 1)
        limits = ", ".join(f"{CRITERION_NAMES[i]} {c:.0%}" for i, c in enumerate(crit) if c >= 0.005)
        print(f"| {label} | {s.step_count} | {wall:.0f} | " + " | ".join(f"{x:+.1e}" for x in at)
              + f" | {np.abs(e).max():.1e} | {limits} |", flush=True)


def cavity(args):
    import time

    from sph.fragmentation.config import Numerics
    from test_sph_cavity_waves import cavity as run_cavity

    times = (25e-6, 50e-6, 100e-6, 150e-6, 200e-6)
    print(f"6 cm basalt target of {args.n_target} particles, 3.2 km/s, 30 deg; per time: energy error, undamaged "
          "fraction, rms pressure of the undamaged particles [MPa], mean damage")
    print("| numerics | steps | wall [s] | " + " | ".join(f"{t * 1e6:.0f} us" for t in times) + " |")
    print("|---" * (len(times) + 3) + "|")
    for label, num in (("default", Numerics()), ("damage_limit = 1e-12", Numerics(damage_limit=1e-12)),
                       ("av_alpha = 3, av_beta = 6", Numerics(av_alpha=3.0, av_beta=6.0)),
                       ("av_conductivity = 1", Numerics(av_conductivity=1.0))):
        t0 = time.perf_counter()
        s, rows = run_cavity(num, args.n_target, times)
        cells = [f"{r['energy_error']:+.1e}, {r['undamaged']:.2f}, {r['p_rms'] / 1e6:.0f}, {r['damage']:.2f}" for r in rows]
        print(f"| {label} | {s.step_count} | {time.perf_counter() - t0:.0f} | " + " | ".join(cells) + " |", flush=True)


def grazing_catalog(args):
    import tempfile
    import time

    from test_sph_hard_impacts import grazing_catalog as one

    print("| N target | phi | Q_eff/Q*_D | Eq. (23) there | run's Q_eff/Q*_D | Eq. (23) there | M_lr | M_lf "
          "| impactor in LR | fragments | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in args.n_target:
        for phi in (75.0, 80.0, 85.0):
            t0 = time.perf_counter()
            with tempfile.TemporaryDirectory(prefix="bench_graze_") as d:
                c = one(phi, n, d)
            print(f"| {n} | {phi:g} | {c['q_eff_ratio']:.3f} | {c['eq23']:.3f} | {c['q_run_ratio']:.3f} | {c['eq23_run']:.3f} "
                  f"| {c['m_lr']:.3f} | {c['m_lf']:.4f} "
                  f"| {c['impactor_in_lr']:.3f} | {c['n_fragments']} | {time.perf_counter() - t0:.0f} |", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    c = sub.add_parser("collisional")
    c.add_argument("--t-end", default="4 Gyr")
    c.add_argument("--output-every", default="500 Myr")
    c.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    d = sub.add_parser("sph-divergence")
    d.add_argument("--out", default="/tmp/bench_stability_sph")
    i = sub.add_parser("invert-hard")
    i.add_argument("--trials", type=int, default=40)
    i.add_argument("--data", default="../shared/data")
    sub.add_parser("tensile")
    t = sub.add_parser("tiny-projectile")
    t.add_argument("--n-target", type=int, default=2000)
    ce = sub.add_parser("cratering-energy")
    ce.add_argument("--n-target", type=int, default=3000)
    ce.add_argument("--t-end", type=float, default=2.0)
    ce.add_argument("--levels", type=int, choices=(1, 2, 3), default=3, help="how many of the criteria levels to run")
    cv = sub.add_parser("cavity")
    cv.add_argument("--n-target", type=int, default=2000)
    h = sub.add_parser("hard-impacts")
    h.add_argument("--n-target", type=int, default=2000)
    h.add_argument("--t-handoff", type=float, default=10.0)
    h.add_argument("--grazing-n", type=int, nargs="+", default=[1000, 4000])
    g = sub.add_parser("grazing-catalog")
    g.add_argument("--n-target", type=int, nargs="+", default=[1000, 4000])
    args = ap.parse_args()
    {"collisional": collisional_cases, "sph-divergence": sph_divergence, "invert-hard": invert_hard,
     "tensile": tensile, "tiny-projectile": tiny_projectile, "hard-impacts": hard_impacts,
     "cratering-energy": cratering_energy, "cavity": cavity,
     "grazing-catalog": grazing_catalog}[args.what](args)


if __name__ == "__main__":
    main()
