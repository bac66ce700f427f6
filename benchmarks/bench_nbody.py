"""Benchmarks of the hand-off and the reaccumulation: cost and error.

    PYTHONPATH=src python benchmarks/bench_nbody.py contact      # one-pass contact merging at 1e4, 1e5
    PYTHONPATH=src python benchmarks/bench_nbody.py steps        # REBOUND per-step cost vs N (+ a fast body)
    PYTHONPATH=src python benchmarks/bench_nbody.py history      # when, in the paper's 50,000 steps, the catalog changes
    PYTHONPATH=src python benchmarks/bench_nbody.py shortcuts    # each cheaper setting vs the full one
    PYTHONPATH=src python benchmarks/bench_nbody.py ensemble     # full vs fast over many collision-order seeds
    PYTHONPATH=src python benchmarks/bench_nbody.py whole        # whole reaccumulation of 1e4 and 1e5 scenes
    PYTHONPATH=src python benchmarks/bench_nbody.py knife [--plot knife.png]
                                                                 # a clump near zero energy: outcome vs dt, theta
    PYTHONPATH=src python benchmarks/bench_nbody.py real --state impact.h5 [--previous t_3s.h5]
                                                                 # real SPH output: fast vs paper preset

``knife`` runs clumps of equal spheres (:func:`sph.synthetic.virial_clump`) from bound (T/|W| =
0.5) through the knife edge (T/|W| = 1, zero energy) to unbound, for each time step and tree
opening angle and two clump seeds, and reports the largest body's mass fraction: how much of an
outcome near the edge belongs to the numerics and how much to the initial draw.

Scenes are synthetic post-impact states of the velocity-field model of :mod:`sph.synthetic`
(cratering, catastrophic, supercatastrophic; D_pb = 10 km), not SPH output, except for
``real``, which hands off a state written by ``breakups sph`` / :func:`sph.fragmentation.runner.run`
and runs hand-off, reaccumulation and catalog through :func:`sph.pipeline.run_impact`, one
run directory per preset and seed under ``--workdir`` (a killed run resumes from its
checkpoint). Results are also written as JSON (``--out``, default
/tmp/bench_nbody_<command>.json); ``shortcuts``, ``ensemble``, ``whole`` and ``real`` skip
entries already in that file, so a killed benchmark resumes.
Timings on a shared machine: run more than once and take the best.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from sph.catalog.fragments import _final_owner, build_catalog
from sph.handoff import Bodies, HandoffWarning, handoff, merge_contacts
from sph.reaccumulation.nbody import Reaccumulation, ReaccumulationSettings
from sph.pipeline import fast_reaccumulation
from sph.synthetic import hcp_sphere, synthetic_breakup

SCENES = ("cratering", "catastrophic", "supercatastrophic")


def scene(name, n, seed=1):
    st = synthetic_breakup(n, name, seed=seed, impactor_particles=max(20, n // 300))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HandoffWarning)
        h = handoff(st)
    return st, h


def best_of(fn, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


# ---------------------------------------------------------------------------------------------


def bench_contact(args):
    rows = []
    for n in (10_000, 100_000):
        x = hcp_sphere(n, 5e3)
        a = float(np.min(np.linalg.norm(x[1:] - x[0], axis=1)))
        intact = Bodies(x, np.zeros_like(x), np.full(len(x), 1e11), np.full(len(x), 0.5525 * a))
        merge_contacts(Bodies(x[:50], np.zeros((50, 3)), np.ones(50), np.full(50, 0.5525 * a)))  # compile
        t, (out, _, rounds) = best_of(lambda: merge_contacts(intact), args.repeat)
        rows.append({"case": f"intact HCP sphere, N = {len(x)}", "seconds": t, "bodies": len(out), "rounds": rounds})
        st = synthetic_breakup(n, "catastrophic", seed=1)
        sp = Bodies(st.x, st.v, st.m, np.cbrt(3 * st.m / (4 * np.pi * st.rho)))
        t, (out, _, rounds) = best_of(lambda: merge_contacts(sp), args.repeat)
        rows.append({"case": f"synthetic catastrophic, N = {st.n}", "seconds": t, "bodies": len(out),
                     "rounds": rounds})
    # the same intact 1e4 body resolved by REBOUND itself, pair by pair (the pathology avoided)
    x = hcp_sphere(10_000, 5e3)
    a = float(np.min(np.linalg.norm(x[1:] - x[0], axis=1)))
    b = Bodies(x, np.zeros_like(x), np.full(len(x), 1e11), np.full(len(x), 0.5525 * a))
    s = ReaccumulationSettings(dt=5.0, n_steps=1, contact_rule="overlap", check_interval=1)
    t0 = time.perf_counter()
    r = Reaccumulation(b, s).run()
    rows.append({"case": f"same body, first REBOUND step with every contact left to linetree, N = {len(x)}",
                 "seconds": time.perf_counter() - t0, "bodies": len(r.bodies), "rounds": 1})
    print(f"{'case':<78} {'time [s]':>9} {'bodies':>7} {'passes':>6}")
    for r_ in rows:
        print(f"{r_['case']:<78} {r_['seconds']:9.3f} {r_['bodies']:7d} {r_['rounds']:6d}")
    return rows


def bench_steps(args):
    rows = []
    rng = np.random.default_rng(0)
    for n in (1000, 3000, 10_000, 30_000, 100_000):
        R = 20e3
        x = rng.normal(size=(n, 3))
        x *= (R * rng.random(n) ** (1 / 3) / np.linalg.norm(x, axis=1))[:, None]
        r = np.full(n, 0.25 * R * n ** (-1 / 3))
        v = x / R * 3.0 + rng.normal(size=(n, 3)) * 0.5  # slow expansion, speeds ~ few m/s
        b = merge_contacts(Bodies(x, v, 2700 * 4 / 3 * np.pi * r ** 3, r), "overlap")[0]
        for label, extra in (("", None), (" + one 5 km/s body (ballistic)", 30.0), (" + one 5 km/s body in REBOUND", math.inf)):
            if extra is not None and n > 10_000:
                continue
            bb = b
            if extra is not None:
                bb = Bodies(np.vstack([b.x, [[R, 0, 0]]]), np.vstack([b.v, [[5e3, 0, 0]]]), np.append(b.m, 1e9),
                            np.append(b.r, 5.0))
            steps = 10 if n <= 10_000 and extra is None else 3
            s = ReaccumulationSettings(dt=5.0, n_steps=steps + 1, check_interval=1,
                                       ballistic_factor=extra if extra is not None else 30.0)
            run = Reaccumulation(bb, s)
            run.run(stop_after_steps=1)  # set-up, first check
            t0 = time.perf_counter()
            run.run(stop_after_steps=steps)
            per = (time.perf_counter() - t0) / steps
            rows.append({"n": len(bb), "case": label, "seconds_per_step": per, "body_steps_per_s": len(bb) / per})
            print(f"N = {len(bb):7d}{label:<34} {per * 1e3:9.2f} ms/step  {len(bb) / per:10.3g} body-steps/s",
                  flush=True)
    return rows


def masses_at(h, r, t):
    """Fragment masses at time t, from the hand-off bodies and the merge log up to t."""
    keep = r.merges["t"] <= t
    owner = _final_owner(len(h.bodies), r.merges["survivor"][keep], r.merges["absorbed"][keep])
    m = np.bincount(owner, weights=h.bodies.m, minlength=len(h.bodies))
    return np.sort(m[m > 0])[::-1]


def sfd_distance(m_a, m_b, m_min, n_min=5):
    """max |log10 N_a(>=m) - log10 N_b(>=m)| over the masses of both above m_min (resolution)
    where both counts are at least n_min (the top few ranks are M_lr and M_lf's business)."""
    grid = np.unique(np.concatenate([m_a, m_b]))
    grid = grid[grid >= m_min]
    if grid.size == 0:
        return 0.0
    na = np.searchsorted(-m_a, -grid, side="right")
    nb = np.searchsorted(-m_b, -grid, side="right")
    ok = (na >= n_min) & (nb >= n_min)
    d = np.abs(np.log10(np.maximum(na, 1)) - np.log10(np.maximum(nb, 1)))
    return float(d[ok].max()) if np.any(ok) else float("inf")


def summary_of(st, h, r):
    cat = build_catalog(st, h, r)
    s = cat.summary()
    return cat, {"n_fragments": s["n_fragments"], "lr_exists": bool(s["largest_remnant_exists"]),
                 "M1": float(cat.mass[0] / cat.total_mass),
                 "M_lr": s["M_lr/M_tot"],
                 "M_lf": s["M_lf/M_tot"], "q": s["q"]}


def bench_history(args):
    out = {}
    for name in args.scenes:
        st, h = scene(name, args.n)
        t0 = time.perf_counter()
        r = Reaccumulation(h.bodies, ReaccumulationSettings()).run()
        wall = time.perf_counter() - t0
        final = masses_at(h, r, r.t_end)
        m_min = 8 * np.median(st.m)
        print(f"\n{name}: N_sph = {st.n}, {len(h.bodies)} bodies after hand-off, full run {wall:.1f} s "
              f"({r.steps} steps, {r.stop_reason}), last merger at t = {r.merges['t'].max() if r.merges['t'].size else 0:.0f} s")
        print(f"{'t [s]':>8} {'step':>6} {'M1/M1_end':>10} {'M2/M2_end':>10} {'N_frag':>7} {'SFD dist':>9} {'mergers':>8}")
        rows = []
        for frac in (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0):
            t = min(frac * r.settings.duration, r.t_end)  # fractions of the paper's 50,000 steps
            m = masses_at(h, r, t)
            row = {"t": t, "step": int(round(t / 5.0)), "M1_ratio": float(m[0] / final[0]),
                   "M2_ratio": float(m[1] / final[1]) if m.size > 1 and final.size > 1 else 1.0,
                   "n": int(m.size), "sfd": sfd_distance(m, final, m_min),
                   "mergers": int(np.count_nonzero(r.merges["t"] <= t))}
            rows.append(row)
            print(f"{t:8.0f} {row['step']:6d} {row['M1_ratio']:10.4f} {row['M2_ratio']:10.4f} {row['n']:7d} "
                  f"{row['sfd']:9.3f} {row['mergers']:8d}")
        out[name] = {"n_sph": st.n, "bodies": len(h.bodies), "wall": wall, "rows": rows,
                     "last_merger": float(r.merges["t"].max()) if r.merges["t"].size else 0.0}
    return out


VARIANTS = {
    "full (paper)": {},
    "theta 0.3": dict(opening_angle=0.3),
    "cutoff 40 R_pb": dict(cutoff_factor=40.0),
    "cutoff 10 R_pb": dict(cutoff_factor=10.0),
    "cutoff 5 R_pb": dict(cutoff_factor=5.0),
    "dt_max 20 s": dict(dt_max=20.0, dt_growth_time=1000.0),
    "dt_max 50 s": dict(dt_max=50.0, dt_growth_time=1000.0),
    "dt_max 100 s": dict(dt_max=100.0, dt_growth_time=1000.0),
    "quiet 20000 s": dict(quiet_time=20_000.0),
    "quiet 50000 s": dict(quiet_time=50_000.0),
    "all in REBOUND": dict(ballistic_factor=math.inf),
    "ballistic 10 v_esc": dict(ballistic_factor=10.0),
    "fast preset": "fast",
}
#: REBOUND's collision-order seeds: the same physics resolved in another order. The spread of
#: the full setting over them is the floor below which a shortcut's effect means nothing.
SEEDS = (1, 2, 3)


def bench_shortcuts(args, done):
    out = dict(done)
    for name in args.scenes:
        st, h = scene(name, args.n)
        m_min = 8 * np.median(st.m)
        print(f"\n{name}: N_sph = {st.n}, {len(h.bodies)} bodies after hand-off; seeds {SEEDS}; "
              f"differences against the full setting with seed {SEEDS[0]}")
        print(f"{'setting':<19} {'wall [s]':>8} {'steps':>6} {'N_frag':>11} {'M1/M_tot':>15} {'M_lf/M_tot':>17} "
              f"{'max|dM1|/M1':>11} {'max|dMlf|/Mlf':>13} {'SFD dist':>8} {'q':>12}")
        ref = None
        for label, changes in VARIANTS.items():
            rows = []
            for seed in SEEDS:
                key = f"{name}|{args.n}|{label}|{seed}"
                if key not in out:
                    s = (fast_reaccumulation(seed=seed) if changes == "fast"
                         else ReaccumulationSettings(seed=seed, **changes))
                    t0 = time.perf_counter()
                    r = Reaccumulation(h.bodies, s).run()
                    wall = time.perf_counter() - t0
                    cat, summ = summary_of(st, h, r)
                    out[key] = dict(summ, wall=wall, steps=r.steps, stop=r.stop_reason, masses=cat.mass.tolist())
                    _save(args.out, out)
                rows.append(out[key])
            if ref is None:
                ref = rows[0]
            mr = np.asarray(ref["masses"])
            M1 = np.array([e["M1"] for e in rows])
            Mlf = np.array([e["M_lf"] for e in rows])
            nf = np.array([e["n_fragments"] for e in rows])
            q = np.array([e["q"] for e in rows])
            d1 = np.max(np.abs(M1 / ref["M1"] - 1.0))
            dlf = np.max(np.abs(Mlf / ref["M_lf"] - 1.0)) if ref["M_lf"] > 0 else float("nan")
            sfd = max(sfd_distance(np.asarray(e["masses"]), mr, m_min) for e in rows)
            wall = min(e["wall"] for e in rows)
            steps = int(np.median([e["steps"] for e in rows]))
            print(f"{label:<19} {wall:8.1f} {steps:6d} {nf.min():5d}-{nf.max():<5d} {M1.min():7.4f}-{M1.max():<7.4f} "
                  f"{Mlf.min():8.4g}-{Mlf.max():<8.4g} {d1:11.3f} {dlf:13.3f} {sfd:8.3f} {q.min():5.2f}..{q.max():<5.2f}",
                  flush=True)
    return out


def bench_ensemble(args, done):
    """The full and the fast setting over many collision-order seeds: mean and spread."""
    out = dict(done)
    seeds = range(1, args.seeds + 1)
    for name in args.scenes:
        st, h = scene(name, args.n)
        print(f"\n{name}: N_sph = {st.n}, {len(h.bodies)} bodies after hand-off, {args.seeds} seeds")
        print(f"{'setting':<14} {'wall [s]':>8} {'M1/M_tot':>17} {'M_lf/M_tot':>17} {'N_frag':>13} {'q':>13}")
        for label in ("full (paper)", "fast preset"):
            rows = []
            for seed in seeds:
                key = f"{name}|{args.n}|{label}|{seed}"
                if key not in out:
                    s = fast_reaccumulation(seed=seed) if label == "fast preset" else ReaccumulationSettings(seed=seed)
                    t0 = time.perf_counter()
                    r = Reaccumulation(h.bodies, s).run()
                    wall = time.perf_counter() - t0
                    _, summ = summary_of(st, h, r)
                    out[key] = dict(summ, wall=wall, steps=r.steps, stop=r.stop_reason)
                    _save(args.out, out)
                rows.append(out[key])

            def ms(k):
                a = np.array([e[k] for e in rows], float)
                return f"{np.nanmean(a):8.4g} +- {np.nanstd(a):<6.2g}"

            wall = np.mean([e["wall"] for e in rows])
            print(f"{label:<14} {wall:8.1f} {ms('M1')} {ms('M_lf')} {ms('n_fragments')} {ms('q')}", flush=True)
    return out


def bench_whole(args, done):
    out = dict(done)
    for n in args.sizes:
        for name in args.scenes:
            for label, settings in (("fast preset", fast_reaccumulation()), ("full (paper)", ReaccumulationSettings())):
                key = f"{name}|{n}|{label}"
                if key in out:
                    e = out[key]
                else:
                    if label.startswith("full") and n > args.full_max:
                        continue
                    st, h = scene(name, n)
                    t0 = time.perf_counter()
                    r = Reaccumulation(h.bodies, settings, progress=args.progress).run()
                    wall = time.perf_counter() - t0
                    _, summ = summary_of(st, h, r)
                    e = out[key] = dict(summ, wall=wall, steps=r.steps, bodies=len(h.bodies), stop=r.stop_reason,
                                        n_sph=st.n)
                    _save(args.out, out)
                print(f"{name:<18} N_sph = {e['n_sph']:6d} {e['bodies']:6d} bodies  {label:<13} {e['wall']:8.1f} s "
                      f"{e['steps']:6d} steps ({e['stop']}); M1/M_tot = {e['M1']:.4f}, M_lf/M_tot = {e['M_lf']:.4g}, "
                      f"N_frag = {e['n_fragments']}", flush=True)
    return out


def bench_knife(args, done):
    """Largest-body fraction of virial clumps against dt and the opening angle (module docstring)."""
    out = dict(done)
    ratios, dts, thetas, seeds = (0.5, 0.9, 1.0, 1.1), (5.0, 10.0, 20.0, 40.0), (0.3, 0.5, 1.0), (1, 2)
    duration = 2e5
    from sph.synthetic import virial_clump

    for f in ratios:
        for seed in seeds:
            b = virial_clump(args.clump_n, f, seed=seed)
            for dt in dts:
                for th in thetas:
                    key = f"{f}|{seed}|{dt}|{th}"
                    if key not in out:
                        s = ReaccumulationSettings(dt=dt, n_steps=int(round(duration / dt)), opening_angle=th,
                                                   cutoff_radius=4e4)
                        t0 = time.perf_counter()
                        r = Reaccumulation(b, s).run()
                        _, bodies, _ = r.fragments()
                        out[key] = dict(largest=float(bodies.m.max() / b.total_mass), n=len(bodies),
                                        wall=time.perf_counter() - t0, steps=r.steps,
                                        steps_per_s=r.steps / max(time.perf_counter() - t0, 1e-9))
                        _save(args.out, out)
                    e = out[key]
                    print(f"T/|W| = {f:3.1f} seed {seed} dt = {dt:5.1f} s theta = {th:3.1f}: largest "
                          f"{e['largest']:.3f} of the mass, {e['n']:4d} bodies, {e['wall']:6.1f} s wall", flush=True)
    print(f"{'T/|W|':>6s} {'seed':>4s} {'largest: min-max over dt, theta':>34s} {'spread':>7s}")
    for f in ratios:
        for seed in seeds:
            vals = [out[f"{f}|{seed}|{dt}|{th}"]["largest"] for dt in dts for th in thetas]
            print(f"{f:6.1f} {seed:4d} {min(vals):16.3f} - {max(vals):.3f} {max(vals) - min(vals):16.3f}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import matplotlib.ticker

        fig, axes = plt.subplots(1, len(ratios), figsize=(3.2 * len(ratios), 3.2), sharey=True)
        for ax, f in zip(axes, ratios):
            for th, colour in zip(thetas, ("C0", "C1", "C2")):
                for seed, style in zip(seeds, ("-o", "--s")):
                    ax.plot(dts, [out[f"{f}|{seed}|{dt}|{th}"]["largest"] for dt in dts], style, color=colour,
                            ms=4, label=f"theta = {th}, clump {seed}")
            ax.set_xscale("log")
            ax.set_xticks(dts)
            ax.set_xticklabels([f"{d:g}" for d in dts])
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.set_xlabel("N-body time step dt [s]")
            ax.set_title(f"T/|W| = {f}")
        axes[0].set_ylabel("largest body / clump mass")
        axes[0].legend(fontsize=6)
        fig.suptitle(f"A clump of {args.clump_n} spheres near zero energy: outcome against dt and theta", fontsize=9)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=130)
        print(f"figure: {args.plot}")
    return out


def bench_real(args, done):
    """Hand-off, reaccumulation and catalog of a real SPH state, fast preset against the paper's."""
    import tomllib

    from sph.fragmentation.config import FragmentationConfig
    from sph.pipeline import ImpactConfig, paper_reaccumulation, run_impact
    from sph.fragmentation.snapshots import read_snapshot

    if not args.state:
        raise SystemExit("real: --state (an SPH snapshot at t_handoff) is required")
    snap = read_snapshot(args.state, groups=False)
    frag = FragmentationConfig.from_dict(tomllib.loads(snap.attrs["config"]))
    previous = read_snapshot(args.previous, groups=False).state if args.previous else None
    n = snap.state.n
    m_min = 8 * np.median(snap.state.m)
    out = dict(done)
    presets = {"fast": fast_reaccumulation, "paper": paper_reaccumulation}
    print(f"{args.state}: N_sph = {n}, t = {snap.state.t:g} s; seeds {args.real_seeds}")
    print(f"{'preset':<6} {'seed':>4} {'bodies':>7} {'handoff':>8} {'reacc [s]':>9} {'steps':>6} {'stop':<15} "
          f"{'N_frag':>6} {'M_lr/M_pb':>9} {'M_lf/M_pb':>9} {'q':>6} {'SFD dist':>8}")
    for label in args.presets:
        for seed in args.real_seeds:
            key = f"{n}|{label}|{seed}"
            if key not in out:
                cfg = ImpactConfig(fragmentation=frag, reaccumulation=presets[label](seed=seed))
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", HandoffWarning)
                    run = run_impact(cfg, Path(args.workdir) / f"n{n}_{label}_seed{seed}", state=snap.state,
                                     previous=previous, resume=True, progress=args.progress, log=lambda msg: None)
                s = run.catalog.summary()
                out[key] = {"n_sph": n, "preset": label, "seed": seed, "bodies": len(run.handoff.bodies),
                            "timings": run.timings, "steps": run.reaccumulation.steps,
                            "stop": run.reaccumulation.stop_reason, "n_fragments": s["n_fragments"],
                            "lr_exists": bool(s["largest_remnant_exists"]), "M_lr": s["M_lr/M_pb"],
                            "M_lf": s["M_lf/M_pb"], "M1": float(run.catalog.mass[0] / run.catalog.total_mass),
                            "q": s["q"], "masses": run.catalog.mass.tolist()}
                _save(args.out, out)
            e = out[key]
            ref = out.get(f"{n}|paper|{args.real_seeds[0]}")
            dist = (sfd_distance(np.asarray(e["masses"]), np.asarray(ref["masses"]), m_min)
                    if ref is not None else float("nan"))
            print(f"{label:<6} {seed:4d} {e['bodies']:7d} {e['timings']['handoff']:8.1f} "
                  f"{e['timings']['reaccumulate']:9.1f} {e['steps']:6d} {e['stop']:<15} {e['n_fragments']:6d} "
                  f"{e['M_lr']:9.4f} {e['M_lf']:9.4f} {e['q']:6.2f} {dist:8.3f}", flush=True)
    return out


def _save(path, data):
    tmp = Path(str(path) + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, default=float))
    tmp.replace(path)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("command", choices=("contact", "steps", "history", "shortcuts", "ensemble", "whole", "real",
                                        "knife"))
    p.add_argument("--n", type=int, default=10_000, help="SPH particles of the scenes (history, shortcuts)")
    p.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000], help="scene sizes (whole)")
    p.add_argument("--full-max", type=int, default=10_000, help="largest scene also run with the full setting (whole)")
    p.add_argument("--scenes", nargs="+", default=["cratering", "catastrophic"], choices=SCENES)
    p.add_argument("--repeat", type=int, default=3, help="repetitions of the timings (best taken)")
    p.add_argument("--seeds", type=int, default=8, help="collision-order seeds (ensemble)")
    p.add_argument("--out", help="JSON output (default /tmp/bench_nbody_<command>.json)")
    p.add_argument("--state", help="SPH snapshot at t_handoff (real)")
    p.add_argument("--previous", help="an earlier snapshot of the same run, for the damage condition (real)")
    p.add_argument("--presets", nargs="+", default=["fast", "paper"], choices=("fast", "paper"), help="(real)")
    p.add_argument("--real-seeds", type=int, nargs="+", default=[1], help="collision-order seeds (real)")
    p.add_argument("--workdir", default="/tmp/bench_nbody_real", help="run directories (real)")
    p.add_argument("--progress", action="store_true")
    p.add_argument("--clump-n", type=int, default=150, help="spheres per clump (knife)")
    p.add_argument("--plot", help="figure of the outcomes (knife)")
    args = p.parse_args(argv)
    args.out = Path(args.out or f"/tmp/bench_nbody_{args.command}.json")
    resumable = ("shortcuts", "ensemble", "whole", "real", "knife")
    done = json.loads(args.out.read_text()) if args.out.exists() and args.command in resumable else {}
    print(f"# bench_nbody {args.command}  ({time.strftime('%Y-%m-%d %H:%M')}, {'real SPH state' if args.command == 'real' else 'synthetic scenes'})")
    fn = {"contact": bench_contact, "steps": bench_steps, "history": bench_history}.get(args.command)
    if fn is None:
        fn = {"shortcuts": bench_shortcuts, "ensemble": bench_ensemble, "whole": bench_whole,
              "real": bench_real, "knife": bench_knife}[args.command]
        result = fn(args, done)
    else:
        result = fn(args)
    _save(args.out, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
