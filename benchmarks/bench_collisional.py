"""Benchmark of the Monte-Carlo collisional model: cost and error.

Cost: CPU time (this process: user + system) per simulated Gyr of the Boulder main belt + Flora case (two populations,
examples/main_belt_flora.toml) on 100 and 200 logarithmic bins (and the Boulder code's own 112),
with steps, rejected steps and ms per step.

Error: how N(>=1, 10, 100 km) of the main belt and N(>=1 km) of Flora at the end change with the
bin mass ratio and with the step-size limits (max_courant, max_loss_fraction), against a
reference run (Boulder bins, tight limits), each as the mean over several seeds; the seed
scatter is printed beside it, since a difference below it is not resolved.

Cost against error, issue 11: CPU time per seed of the whole 1.4 Gyr main belt + Flora example
(before/after) beside the distance of each seed's N(>=1, 10, 100 km) of both populations to the
Boulder code's five-seed band (and the 4 Gyr main-belt seed's CPU time).

    PYTHONPATH=src python benchmarks/bench_collisional.py timing --t-end 200
    PYTHONPATH=src python benchmarks/bench_collisional.py accuracy --t-end 500 --seeds 3 [--cases limits bins]
    PYTHONPATH=src python benchmarks/bench_collisional.py band [--seeds 1 2 3 4 5] [--boulder-ob DIR] [--gyr4]
        [--limits MAX_LOSS TARGET_LOSS MAX_COURANT] [--set SECTION.KEY=VALUE ...] [--save FILE.csv]
    PYTHONPATH=src python benchmarks/bench_collisional.py rates [--set SECTION.KEY=VALUE ...]
    PYTHONPATH=src python benchmarks/bench_collisional.py scatter A.csv B.csv|boulder
    PYTHONPATH=src python benchmarks/bench_collisional.py decompose [--seeds 1 2 3] [--d 10] [--classes 10 20 50 100 200]

(band: the example's own step limits unless --limits; the mean and relative standard deviation
of each quantity over the seeds are printed below the table; --save writes seed, CPU s, steps and
the six N(>=D) per seed; each seed is also judged against the band of the Boulder code's 15 seeds.
scatter: two such files ("boulder": the Boulder code's 15 seeds), mean and standard deviation of
each N(>=D), the variance ratio with its two-sided F-test and the Brown-Forsythe test (Levene's
with medians, robust to an outlying seed). decompose: which collisions make the main belt's
N(>=D) differ between seeds, see its docstring. rates: no draws; the expected net change per Myr
of the main belt's N(>=D) from its own collisions at t = 0 against the Boulder code's, see
:func:`rates`. --set overrides an entry of the example, e.g. --set fragments.tail_turnover='"exact"'.)
"""
from __future__ import annotations

import argparse
import copy
import resource
import tomllib
from pathlib import Path

import numpy as np

from collisional.config import load_config
from collisional.evolution import YEAR, Engine

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "main_belt_flora.toml"
EXAMPLE_4GYR = ROOT / "examples" / "main_belt_4gyr.toml"
D_KM = (1.0, 10.0, 100.0)

#: N(>=1, 10, 100 km) after 1.4 Gyr of the Boulder code's main belt + Flora test, seeds -1 ... -5
#: (github.com/miroslavbroz/boulder at 6162461, gfortran -O3, test_flora inputs as in
#: ../shared/data/boulder, boulder.in seed changed; 70-82 s of CPU per seed on this machine
#: under load), read from each ob.data with collisional.boulder.read_ob and the estimator of
#: collisional.io.Run.cumulative_at. Rows: seeds; columns: main belt 1, 10, 100 km, Flora 1, 10,
#: 100 km. Recompute with --boulder-ob DIR (DIR/boulder_s1/ob.data ... DIR/boulder_s5/ob.data).
BOULDER_1P4GYR = [[1567752.7, 9939.2, 219.4, 5556.7, 25.1, 1.0],
                  [1235417.2, 10267.8, 218.2, 5828.2, 35.0, 1.0],
                  [1150008.1, 10171.6, 228.9, 7218.0, 30.7, 1.0],
                  [1154977.5, 9981.7, 220.5, 5809.4, 37.1, 1.0],
                  [1323816.9, 10071.9, 219.7, 5615.2, 31.4, 1.0]]
#: The same for seeds -6 ... -15 (the same build and inputs; issue 11, session 4): the Boulder
#: code's own seed-to-seed scatter, against which its five-seed band is narrow (at MB 10 km 8 of
#: these 10 seeds lie outside it; none lies inside it at all six points).
BOULDER_1P4GYR_MORE = [[1830256.5, 10753.4, 218.4, 5712.8, 31.9, 1.0],
                       [1116997.6, 9847.6, 219.8, 6381.1, 25.7, 1.0],
                       [1235920.8, 10943.9, 219.7, 8482.9, 28.4, 1.0],
                       [1432555.3, 9669.7, 222.5, 5977.6, 35.2, 1.0],
                       [1302857.3, 10373.2, 222.9, 5788.7, 28.9, 1.0],
                       [1054889.4, 10127.3, 228.1, 7854.3, 32.8, 1.0],
                       [1495051.2, 11257.7, 229.0, 6087.0, 29.6, 1.0],
                       [1576162.2, 10977.7, 223.7, 5552.1, 32.6, 1.0],
                       [1088248.9, 10091.2, 224.0, 6757.9, 38.9, 1.0],
                       [1427859.5, 10679.2, 221.4, 5418.7, 32.9, 1.0]]

#: Expected net change per Myr of the main belt's N(>=D) by main belt on main belt collisions at
#: t = 0 (the test_flora initial bins), from the lower edge of our bin k (key; the Boulder code's
#: bin k + 1) upwards: the Boulder code's ucrm_step_ij at 6162461 (its coll_rate, focusing_factor,
#: ucrm_ejecta_mass, ucrm_partition, tail bins from ucrm_update_arrs) with its stochastic rounding
#: replaced by the expectation (ncoll x dt), dt = 1 Myr, read from its npop_change of targets and
#: projectiles (a small Fortran driver of ours linked against a local build; issue 11, session 5).
BOULDER_T0_NET = {0: 1.018208e+12, 6: 1.168942e+11, 12: 1.332983e+10, 18: 1.507438e+09, 24: 1.716864e+08,
                  30: 1.897384e+07, 36: 1968741, 42: 190835.4, 48: 17450.84, 51: 4912.827, 54: 1237.507,
                  57: 261.4205, 60: 26.94406, 63: -8.689883, 66: -5.88168, 69: -2.094272, 72: -0.5685709,
                  75: -0.2858599, 81: -0.04072652, 87: -0.006110621}

#: Before issue 11 (commit 6a40dd1): seed 1 of examples/main_belt_flora.toml, CPU seconds
#: (time.process_time, NUMBA_NUM_THREADS=1, numba caches warm), 2 cores shared with a 2-thread job.
BEFORE = {"cpu_s_per_seed": 77.2, "steps": 3590}


def config(t_end_myr, *, n_bins=None, courant=None, loss=None, threads=1):
    raw = tomllib.loads(EXAMPLE.read_text())
    raw = copy.deepcopy(raw)
    raw["run"].update(t_end=f"{t_end_myr} Myr", output_every=f"{t_end_myr} Myr", output="")
    raw.pop("plot", None)
    if n_bins is not None:
        # the Boulder range (first nominal diameter 0.988 m, 112 bins of mass ratio 1.5)
        d0 = 0.987654e-3
        d1 = d0 * 1.5 ** (111 / 3)
        raw["grid"] = {"d_min": d0, "d_max": d1, "n_bins": n_bins}
    num = raw.setdefault("numerics", {})
    num["threads"] = threads
    if courant is not None:
        num["max_courant"] = courant
    if loss is not None:
        num["max_loss_fraction"] = loss
    return load_config(raw, base_dir=EXAMPLE.parent)


def run(cfg, seed):
    eng = Engine(cfg.spec)
    t0 = _cpu()
    res = eng.run(seed)
    wall = _cpu() - t0
    g = cfg.spec.grid
    out = []
    for p, D in ((0, D_KM[0]), (0, D_KM[1]), (0, D_KM[2]), (1, D_KM[0])):
        n = res.number[-1, p]
        cum = np.cumsum(n[::-1])[::-1]
        ok = cum > 0
        out.append(float(np.exp(np.interp(np.log(D * 1e3), np.log(g.edges[:-1][ok]), np.log(cum[ok])))))
    return wall, res.stats, np.array(out)


def timing(args):
    print(f"# main belt + Flora, {args.t_end} Myr, seed 1, threads {args.threads}; best of {args.repeat}")
    print("| bins | mass ratio | pairs | steps (redone) | ms/step | CPU s per simulated Gyr |")
    print("|---|---|---|---|---|---|")
    for nb in args.bins:
        cfg = config(args.t_end, n_bins=None if nb == 112 else nb, threads=args.threads)
        run(config(10, n_bins=None if nb == 112 else nb, threads=args.threads), 1)   # compile, warm caches
        best = None
        for _ in range(args.repeat):
            wall, st, _ = run(cfg, 1)
            best = wall if best is None else min(best, wall)
        g = cfg.spec.grid
        print(f"| {g.n} | {g.mass_ratio:.3f} | {st['n_pairs']} | {st['steps']} ({st['rejected_steps']}) | "
              f"{1e3 * best / st['steps']:.1f} | {best / (args.t_end / 1e3):.1f} |", flush=True)


def accuracy(args):
    seeds = list(range(1, args.seeds + 1))
    cases = [("reference: 112 bins, courant 0.1, loss 0.1", dict(courant=0.1, loss=0.1))]
    if "limits" in args.cases:
        cases += [(f"112 bins, courant {c}, loss {l}", dict(courant=c, loss=l))
                  for c, l in ((1.0, 0.8), (0.5, 0.5), (0.25, 0.25), (0.5, 0.2), (0.5, 0.1), (0.1, 0.5))]
    if "bins" in args.cases:
        cases += [(f"{nb} bins, default limits (courant 0.5, loss 0.2)", dict(n_bins=nb)) for nb in args.bins]
    ref = None
    print(f"# main belt + Flora, {args.t_end} Myr, mean of seeds {seeds}; N(>=D) of the main belt (MB) and Flora (F)")
    print("| case | mass ratio | steps | CPU s | MB 1 km | MB 10 km | MB 100 km | F 1 km | seed scatter (rel. std) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, kw in cases:
        cfg = config(args.t_end, threads=args.threads, **kw)
        vals, walls, steps = [], [], []
        for s in seeds:
            w, st, v = run(cfg, s)
            vals.append(v), walls.append(w), steps.append(st["steps"])
        vals = np.array(vals)
        mean = vals.mean(axis=0)
        rel = vals.std(axis=0, ddof=1) / mean if len(seeds) > 1 else np.zeros(4)
        if ref is None:
            ref = mean
            cells = [f"{m:.4g}" for m in mean]
        else:
            cells = [f"{100 * (m / r - 1):+.1f}%" for m, r in zip(mean, ref)]
        print(f"| {label} | {cfg.spec.grid.mass_ratio:.3f} | {int(np.mean(steps))} | {np.mean(walls):.1f} | "
              + " | ".join(cells) + " | " + ", ".join(f"{100 * r:.1f}%" for r in rel) + " |", flush=True)


def _cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def apply_overrides(raw, overrides):
    """Set ``SECTION.KEY=VALUE`` entries (VALUE in TOML, e.g. '"bin_edge"' or 0.5) in a raw config."""
    for item in overrides or ():
        key, _, value = item.partition("=")
        section, _, name = key.partition(".")
        if not (section and name and value):
            raise SystemExit(f"--set wants SECTION.KEY=VALUE, got {item!r}")
        raw.setdefault(section, {})[name] = tomllib.loads(f"v = {value}")["v"]
    return raw


def whole_run(path, seed, limits=None, overrides=None):
    """One seed of a whole example run (CPU s, SeedResult, Run) after a short warm-up run;
    ``limits``: (max_loss_fraction, target_loss_fraction, max_courant) instead of the example's;
    ``overrides``: SECTION.KEY=VALUE entries (see :func:`apply_overrides`)."""
    from collisional.io import Run
    raw = apply_overrides(tomllib.loads(Path(path).read_text()), overrides)
    if limits is not None:
        raw.setdefault("numerics", {}).update(zip(("max_loss_fraction", "target_loss_fraction", "max_courant"),
                                                  limits))
    warm = copy.deepcopy(raw)
    warm["run"].update(t_end="10 Myr", output_every="10 Myr", output="")
    Engine(load_config(warm, base_dir=Path(path).parent).spec).run(seed)    # compile / load numba caches
    raw["run"]["output"] = ""
    cfg = load_config(raw, base_dir=Path(path).parent)
    c0 = _cpu()
    res = Engine(cfg.spec).run(seed)
    cpu = _cpu() - c0
    return cpu, res, Run.from_results([res], cfg)


def boulder_band(ob_dir=None):
    """(seeds x 6) N(>=D) of the Boulder runs: from ob.data files under ``ob_dir`` or the table."""
    if ob_dir is None:
        return np.array(BOULDER_1P4GYR)
    from collisional.boulder import read_ob
    rows = []
    for path in sorted(Path(ob_dir).glob("boulder_s*/ob.data")):
        ob = read_ob(path)
        rows.append(np.concatenate([ob.cumulative_at(p, 1.4e9, np.array(D_KM) * 1e3) for p in (0, 1)]))
    if not rows:
        raise SystemExit(f"no boulder_s*/ob.data under {ob_dir}")
    return np.array(rows)


def distance_to_band(v, lo, hi):
    """0 inside [lo, hi], else the relative distance to the nearer end (signed: < 0 below)."""
    return np.where(v < lo, v / lo - 1.0, np.where(v > hi, v / hi - 1.0, 0.0))


def band(args):
    b = boulder_band(args.boulder_ob)
    lo, hi = b.min(axis=0), b.max(axis=0)
    b15 = np.vstack([b, BOULDER_1P4GYR_MORE]) if args.boulder_ob is None else b
    lo15, hi15 = b15.min(axis=0), b15.max(axis=0)
    cols = [f"MB {d:g} km" for d in D_KM] + [f"F {d:g} km" for d in D_KM]
    print(f"# main belt + Flora, 1.4 Gyr, Boulder band from {b.shape[0]} seeds; CPU s = user + system "
          f"of this process (NUMBA_NUM_THREADS as set), after a 10 Myr warm-up run")
    print("| seed | CPU s (before: %.1f) | steps | worst step mass error | " % BEFORE["cpu_s_per_seed"]
          + " | ".join(cols) + f" | outside the band | outside the {b15.shape[0]}-seed band |")
    print("|---" * (6 + len(cols)) + "|")
    print("| Boulder band | 70-82 (Fortran) | | | " + " | ".join(f"{a:.4g}-{c:.4g}" for a, c in zip(lo, hi)) + " | | |")
    print(f"| Boulder, {b15.shape[0]} seeds | | | | " + " | ".join(f"{a:.4g}-{c:.4g}" for a, c in zip(lo15, hi15))
          + " | | |")
    cpus, vals, steps = [], [], []
    for seed in args.seeds:
        cpu, res, run = whole_run(EXAMPLE, seed, args.limits, args.set)
        cpus.append(cpu)
        steps.append(res.stats["steps"])
        v = np.concatenate([run.cumulative_at(p, "final", np.array(D_KM) * 1e3) for p in run.populations])
        vals.append(v)
        out, out15 = (", ".join(f"{c} {100 * d:+.1f}%" for c, d in zip(cols, distance_to_band(v, a, z)) if d != 0)
                      or "none" for a, z in ((lo, hi), (lo15, hi15)))
        print(f"| {seed} | {cpu:.2f} | {res.stats['steps']} | {res.stats['worst_step_mass_error']:.1e} | "
              + " | ".join(f"{x:.4g}" for x in v) + f" | {out} | {out15} |", flush=True)
    vals = np.array(vals)
    if args.save:
        np.savetxt(args.save, np.column_stack([args.seeds, cpus, steps, vals]), delimiter=",",
                   header="seed,cpu_s,steps," + ",".join(cols), fmt="%.10g")
    print("| mean | %.2f | | | " % np.mean(cpus) + " | ".join(f"{x:.4g}" for x in vals.mean(axis=0)) + " | | |")
    if len(vals) > 1:
        print("| rel. std | | | | " + " | ".join(f"{100 * x:.1f}%" for x in vals.std(axis=0, ddof=1) / vals.mean(axis=0))
              + " | | |")
    print(f"| Boulder, {b15.shape[0]} seeds: mean | | | | " + " | ".join(f"{x:.4g}" for x in b15.mean(axis=0)) + " | | |")
    print("| Boulder: rel. std | | | | " + " | ".join(
        f"{100 * x:.1f}%" for x in b15.std(axis=0, ddof=1) / b15.mean(axis=0)) + " | | |")
    print(f"\nCPU s per seed: before {BEFORE['cpu_s_per_seed']:.1f}, after {np.mean(cpus):.2f} "
          f"(min {np.min(cpus):.2f}, max {np.max(cpus):.2f}): {BEFORE['cpu_s_per_seed'] / np.mean(cpus):.1f}x")
    if args.gyr4:
        cpu, res, _ = whole_run(EXAMPLE_4GYR, args.seeds[0], args.limits, args.set)
        print(f"main belt alone, 4 Gyr, seed {args.seeds[0]}: {cpu:.2f} CPU s, {res.stats['steps']} steps, "
              f"worst step mass error {res.stats['worst_step_mass_error']:.1e}")


class _ShockEngine(Engine):
    """Engine that adds up, per accepted step, the shock (count - rate dt) g of every pair whose
    collision changes the number ``g`` of main-belt bodies in the bins from ``k_min`` up (see
    :func:`decompose`), by the target's diameter class."""

    def __init__(self, spec, k_min, classes):
        super().__init__(spec)
        pt = self.outcomes()
        g = np.zeros(pt.tp.size)
        for i in np.flatnonzero(pt.tp == 0):          # main-belt targets
            p, K, G, lr, lf, st, o, rows = (pt.pi[i, c] for c in (1, 2, 4, 5, 6, 10, 11, 12))
            v = 0.0
            if not st:                                 # the target leaves its bin, its remnant lands at lr
                v += float(lr >= k_min) - float(K >= k_min)
            v -= float(p == 0 and G >= k_min)          # the projectile
            if lf >= k_min:                            # the largest fragment and the floored tail groups
                tab = pt.tab[o:o + rows]
                v += 1 + tab[:, 4][tab[:, 6] >= k_min].sum()
            g[i] = v
        self.sel = np.flatnonzero(g)
        self.g = g[self.sel]
        self.cls = np.digitize(pt.Dt[self.sel], classes) - 1
        self.shock = np.zeros(len(classes) - 1)
        self.big = []

    def _draw(self, rng, rate, phi, active, lam_dec, N, t, dt):
        out = super()._draw(rng, rate, phi, active, lam_dec, N, t, dt)
        self._last = (rate[self.sel] * dt, out[0][self.sel], t)
        return out

    def _record_breakups(self, out, pt, counts, t, dt):        # called once per accepted step
        lam, c, _ = self._last
        np.add.at(self.shock, self.cls, (c - lam) * self.g)
        for j in np.flatnonzero((c > 0) & (np.abs(self.g) > 300)):
            i = self.sel[j]
            self.big.append((t / (1e6 * YEAR), pt.Dt[i] / 1e3, pt.Dp[i] / 1e3, self.g[j], bool(pt.stays[i])))
        super()._record_breakups(out, pt, counts, t, dt)


def decompose(args):
    """Where the seed-to-seed scatter of the main belt's N(>=D) comes from: per seed, the shock
    sum over accepted steps of (count - rate dt) g per target class (g: the net change of the
    number of main-belt bodies in the bins at D >= ``--d`` per collision of a pair; fragments
    counted as the floored walk places one event's), its correlation with N(>=D) at the end,
    and the collisions with |g| > 300."""
    from collisional.io import Run
    raw = tomllib.loads(EXAMPLE.read_text())
    raw["run"]["output"] = ""
    cfg = load_config(raw, base_dir=EXAMPLE.parent)
    edges = cfg.spec.grid.edges
    k_min = int(np.searchsorted(edges, args.d * 1e3 * (1 - 1e-9)))
    classes = [0.0] + [c * 1e3 for c in args.classes] + [np.inf]
    names = [f"{a / 1e3:g}-{b / 1e3:g} km" for a, b in zip(classes[:-1], classes[1:])]
    print(f"# main belt + Flora, 1.4 Gyr: shock of N(>= {edges[k_min] / 1e3:.3g} km, bins {k_min}+) per target class")
    print("| seed | N(>=D) at the end | " + " | ".join(names) + " | collisions with abs(g) > 300 (t Myr, D_t, d, g) |")
    print("|---" * (3 + len(names)) + "|")
    finals, shocks = [], []
    for seed in args.seeds:
        eng = _ShockEngine(cfg.spec, k_min, classes)
        res = eng.run(seed)
        v = float(Run.from_results([res], cfg).cumulative_at(0, "final", [args.d * 1e3])[0])
        finals.append(v), shocks.append(eng.shock.copy())
        big = ", ".join(f"({t:.0f}, {a:.0f}, {b:.0f}, {gg:.0f}{'' if st else ', leaves'})" for t, a, b, gg, st in eng.big)
        print(f"| {seed} | {v:.5g} | " + " | ".join(f"{x:.0f}" for x in eng.shock) + f" | {big} |", flush=True)
    f, sh = np.array(finals), np.array(shocks)
    if len(f) > 2:
        print("| s.d. | %.0f (%.1f%%) | " % (f.std(ddof=1), 100 * f.std(ddof=1) / f.mean())
              + " | ".join(f"{x:.0f}" for x in sh.std(axis=0, ddof=1)) + " | |")
        corr = [np.corrcoef(f, sh[:, j])[0, 1] if sh[:, j].std() > 0 else np.nan for j in range(sh.shape[1])]
        print("| correlation with N(>=D) | | " + " | ".join(f"{c:+.2f}" for c in corr) + " | |")
        tot = sh.sum(axis=1)
        slope = np.polyfit(tot, f, 1)[0]
        print(f"\nsummed shock: s.d. {tot.std(ddof=1):.0f}, correlation {np.corrcoef(f, tot)[0, 1]:+.2f}, "
              f"regression slope {slope:.2f} (the share of injected bodies still there at the end)")


def rates(args):
    """Expected net change per Myr of the main belt's N(>=D) from main belt on main belt
    collisions at t = 0, ours (the example's pair table; counts = rate x 1 Myr, not drawn;
    remnants that stay in their bin not moved across its edge, as the Boulder code keeps them
    in their moving bin) against the Boulder code's (:data:`BOULDER_T0_NET`). Gains and losses
    of the same bins cancel in these sums, so a difference shows which model puts more bodies
    into the bins above D (fragments, remnants) net of what it removes (targets, projectiles);
    no seed scatter enters."""
    from collisional.evolution import _apply, _step_rates
    raw = apply_overrides(tomllib.loads(EXAMPLE.read_text()), args.set)
    raw["run"]["output"] = ""
    cfg = load_config(raw, base_dir=EXAMPLE.parent)
    eng = Engine(cfg.spec)
    pt = eng.outcomes()
    N = np.stack([p.number for p in cfg.spec.populations]).astype(float)
    M = np.stack([p.mass for p in cfg.spec.populations]).astype(float)
    P, n = N.shape
    mean = np.where(N > 0, M / np.where(N > 0, N, 1.0), eng.m_nominal)
    Next = np.concatenate((eng.tail_counts(N)[0], N), axis=1)
    rate, phi, act = np.empty(pt.tp.size), np.empty(pt.tp.size), np.empty(pt.tp.size, np.int64)
    _step_rates(pt.blocks, pt.sig, pt.is_self, pt.tp, pt.pp, pt.K, pt.L, pt.G, pt.stays, pt.dlog, N, Next,
                eng.ln_mass_ratio, eng.lnr, rate, phi, *(np.zeros((P, n)) for _ in range(3)), act)
    sel = (pt.tp == 0) & (pt.pp == 0) & (rate > 0)
    counts = np.where(sel, rate * 1e6 * YEAR, 0.0)
    gain_n, gain_m, removed, eroded = (np.zeros((P, n)) for _ in range(4))
    _apply(np.flatnonzero(sel).astype(np.int64), counts, np.zeros_like(counts), phi, pt.pf, pt.pi, pt.tab, eng.medges,
           pt.E, pt.F, pt.cls_pop, float(cfg.spec.integer_below), mean, eng.tail_mass, gain_n, gain_m,
           np.zeros(P), removed, np.zeros(P), eroded)
    cum = np.cumsum((gain_n - removed)[0, ::-1])[::-1]
    print(f"# main belt on main belt at t = 0, expected net change of N(>=D) per Myr; overrides: {args.set or 'none'}")
    print("| D (lower edge of bin k) [km] | k | ours | Boulder code | ours / Boulder |")
    print("|---|---|---|---|---|")
    for k, b in BOULDER_T0_NET.items():
        print(f"| {cfg.spec.grid.edges[k] / 1e3:.4g} | {k} | {cum[k]:.4g} | {b:.4g} | {cum[k] / b:.3f} |")


def scatter(args):
    from scipy import stats
    def load(f):            # "boulder": the Boulder code's 15 seeds (no CPU s or steps recorded here)
        if f == "boulder":
            v = np.vstack([BOULDER_1P4GYR, BOULDER_1P4GYR_MORE])
            return np.column_stack([np.arange(1, len(v) + 1), np.zeros(len(v)), np.zeros(len(v)), v])
        return np.loadtxt(f, delimiter=",", ndmin=2)
    a, b = load(args.a), load(args.b)
    cols = [f"MB {d:g} km" for d in D_KM] + [f"F {d:g} km" for d in D_KM]
    def about(name, x):
        run = f", steps {x[:, 2].min():.0f}-{x[:, 2].max():.0f}, CPU s mean {x[:, 1].mean():.2f}" if x[:, 2].any() else ""
        return f"{name} ({len(x)} seeds{run})"
    print(f"# A = {about(args.a, a)}, B = {about(args.b, b)}")
    print("| N(>=D) | A mean | A s.d. (rel.) | B mean | B s.d. (rel.) | B mean / A mean (Welch p) | var B / var A | "
          "F-test p | Brown-Forsythe p |")
    print("|---|---|---|---|---|---|---|---|---|")
    for j, c in enumerate(cols):
        x, y = a[:, 3 + j], b[:, 3 + j]
        if x.std() == 0 and y.std() == 0:
            continue
        ratio = y.var(ddof=1) / x.var(ddof=1)
        cdf = stats.f.cdf(ratio, len(y) - 1, len(x) - 1)
        p_f = 2 * min(cdf, 1 - cdf)
        p_bf = stats.levene(x, y, center="median").pvalue
        p_t = stats.ttest_ind(x, y, equal_var=False).pvalue
        print(f"| {c} | {x.mean():.4g} | {x.std(ddof=1):.3g} ({100 * x.std(ddof=1) / x.mean():.1f}%) | "
              f"{y.mean():.4g} | {y.std(ddof=1):.3g} ({100 * y.std(ddof=1) / y.mean():.1f}%) | "
              f"{y.mean() / x.mean():.3f} ({p_t:.3f}) | {ratio:.2f} | {p_f:.3f} | {p_bf:.3f} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    t = sub.add_parser("timing")
    t.add_argument("--t-end", type=float, default=200.0, help="simulated time [Myr]")
    t.add_argument("--bins", type=int, nargs="+", default=[100, 112, 200])
    t.add_argument("--repeat", type=int, default=2)
    t.add_argument("--threads", type=int, default=1)
    a = sub.add_parser("accuracy")
    a.add_argument("--t-end", type=float, default=500.0, help="simulated time [Myr]")
    a.add_argument("--seeds", type=int, default=3)
    a.add_argument("--threads", type=int, default=1)
    a.add_argument("--cases", nargs="+", default=["limits", "bins"], choices=["limits", "bins"])
    a.add_argument("--bins", type=int, nargs="+", default=[75, 100, 150, 200])
    b = sub.add_parser("band")
    b.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    b.add_argument("--boulder-ob", help="folder with boulder_s*/ob.data (default: the table in this file)")
    b.add_argument("--gyr4", action="store_true", help="also time one 4 Gyr main-belt seed")
    b.add_argument("--limits", type=float, nargs=3, metavar=("MAX_LOSS", "TARGET_LOSS", "MAX_COURANT"),
                   help="step limits instead of the examples' (the defaults of Numerics: 0.2 0.1 0.5)")
    b.add_argument("--save", help="write seed, CPU s, steps and the six N(>=D) per seed to this CSV file")
    b.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="override an entry of the example (TOML value), e.g. fragments.tail_turnover='\"exact\"'")
    r = sub.add_parser("rates")
    r.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="as for band")
    dc = sub.add_parser("decompose")
    dc.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    dc.add_argument("--d", type=float, default=10.0, help="diameter [km]: the bins from the first lower edge >= it")
    dc.add_argument("--classes", type=float, nargs="+", default=[10, 20, 50, 100, 200],
                    help="target-diameter class edges [km]")
    sc = sub.add_parser("scatter")
    sc.add_argument("a", help="CSV file of band --save")
    sc.add_argument("b", help="CSV file of band --save, or 'boulder' (the Boulder code's 15 seeds)")
    args = ap.parse_args()
    {"timing": timing, "accuracy": accuracy, "band": band, "scatter": scatter, "decompose": decompose,
     "rates": rates}[args.what](args)


if __name__ == "__main__":
    main()
