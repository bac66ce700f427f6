"""The SPH step's stress criterion against the full run: cost, and the breakup over SPH seeds.

    PYTHONPATH=src python benchmarks/bench_step_criteria.py [--seeds 0-14] [--variants default,floor1e8]
                                                            [-n 10000] [--out DIR]

Each (variant, seed) is the README's impact (10 km basalt target, 5 km/s, 45 deg, Q_eff/Q*_D = 1,
N target particles, the fast preset) with the variant's step settings and that SPH seed
(``[run] seed``), run by ``sph.pipeline.run_impact`` in DIR/<variant>_s<seed>. Finished runs are
kept, so re-running the command continues. Variants:

- ``default``: the step criteria of ``Numerics`` (stress floor 1e7 Pa);
- ``floor1e8``: stress floor 1e8 Pa (with ``skip_small_values``, a particle whose von Mises
  stress is below 2e8 Pa no longer limits the step: the damaged particles at their yield limit);
- ``floor1e6``: stress floor 1e6 Pa (tighter);
- ``nostress``: no stress criterion.

Prints, per variant: SPH steps and the share the stress criterion set, SPH wall time, and
M_lr/M_pb, M_lf/M_pb and q over the seeds (M_lf as the mean of log10 and its scatter in dex);
then each variant against the default: the difference of the means and its standard error.
Writes DIR/results.csv (one row per run). The scene's outcome scatters over seeds (M_lf by
about 0.3 dex at 1e4), so a shortcut's error is only measured against that scatter.
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

VARIANTS = {"default": {}, "floor1e8": {"stress_floor": 1e8}, "floor1e6": {"stress_floor": 1e6},
            "nostress": {"criteria": ("courant", "density", "energy", "damage")}}


def config(variant: str, seed: int, n_target: int):
    """The ImpactConfig of the README scene with the variant's numerics and SPH seed ``seed``."""
    from dataclasses import replace

    from sph.cli.impact import scene_config
    from sph.fragmentation.config import Scene

    cfg = scene_config(Scene(n_target=n_target, q_eff_ratio=1.0), seed=seed)
    frag = cfg.fragmentation
    return replace(cfg, fragmentation=replace(frag, numerics=replace(frag.numerics, **VARIANTS[variant])))


def run_one(variant: str, seed: int, n_target: int, out: Path) -> dict:
    """Run (or read) one impact; its row: steps, stress share, SPH wall, M_lr, M_lf, q."""
    import h5py

    from sph.fragmentation.integrator import CRITERION_NAMES
    from sph.pipeline import run_impact

    directory = out / f"{variant}_s{seed}"
    start = time.perf_counter()
    with open(directory.parent / "runs.log", "a") as fh:  # the stages' messages
        run = run_impact(config(variant, seed, n_target), directory, resume=directory.exists(), progress=False,
                         log=lambda message: print(message, file=fh, flush=True))
    with h5py.File(directory / "impact.h5", "r") as f:
        criterion = f["diagnostics/criterion"][:]
    s = run.catalog.summary()
    return {"variant": variant, "seed": seed, "n_target": n_target, "sph_steps": int(criterion.size),
            "stress_share": float(np.mean(criterion == CRITERION_NAMES.index("stress"))),
            "sph_wall_s": float(run.timings.get("fragment", math.nan)),
            "m_lr": float(s["M_lr/M_pb"]), "m_lf": float(s["M_lf/M_pb"]), "q": float(s["q"]),
            "wall_s": time.perf_counter() - start}


def _seeds(text: str) -> list[int]:
    if "-" in text:
        lo, hi = (int(x) for x in text.split("-"))
        return list(range(lo, hi + 1))
    return [int(x) for x in text.split(",")]


def report(rows: list[dict]) -> str:
    by = {}
    for r in rows:
        by.setdefault(r["variant"], []).append(r)
    lines = [f"{'variant':<10} {'runs':>4} {'SPH steps':>10} {'stress':>7} {'SPH wall':>9} {'M_lr':>14} "
             f"{'log10 M_lf':>16} {'q median':>9}"]
    stats = {}
    for name, rs in by.items():
        a = {k: np.array([r[k] for r in rs], float) for k in ("sph_steps", "stress_share", "sph_wall_s", "m_lr", "m_lf", "q")}
        lf = np.log10(a["m_lf"])
        stats[name] = (a, lf)
        lines.append(f"{name:<10} {len(rs):>4} {a['sph_steps'].mean():>10.0f} {100 * a['stress_share'].mean():>6.0f}% "
                     f"{np.median(a['sph_wall_s']):>8.1f}s {a['m_lr'].mean():>7.3f}+-{a['m_lr'].std(ddof=1) if len(rs) > 1 else 0:.3f} "
                     f"{lf.mean():>8.2f}+-{lf.std(ddof=1) if len(rs) > 1 else 0:.2f} {np.nanmedian(a['q']):>9.2f}")
    if "default" in stats:
        a0, lf0 = stats["default"]
        for name, (a, lf) in stats.items():
            if name == "default" or len(lf) < 2 or len(lf0) < 2:
                continue

            def diff(x, y):
                return x.mean() - y.mean(), math.sqrt(x.var(ddof=1) / x.size + y.var(ddof=1) / y.size)

            dlr, elr = diff(a["m_lr"], a0["m_lr"])
            dlf, elf = diff(lf, lf0)
            q, q0 = a["q"][np.isfinite(a["q"])], a0["q"][np.isfinite(a0["q"])]
            dq, eq = diff(q, q0)
            lines.append(f"{name} - default: SPH steps x{a['sph_steps'].mean() / a0['sph_steps'].mean():.2f}, "
                         f"M_lr {dlr:+.3f} +- {elr:.3f}, log10 M_lf {dlf:+.2f} +- {elf:.2f} dex, "
                         f"mean q {dq:+.2f} +- {eq:.2f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", default="0-4", help="SPH seeds: 'A-B' or 'a,b,c' (default 0-4)")
    p.add_argument("--variants", default="default,floor1e8", help=f"comma-separated, of {', '.join(VARIANTS)}")
    p.add_argument("-n", type=int, default=10_000, help="target particles (default 1e4)")
    p.add_argument("--out", default="bench_step_criteria", help="output directory (default ./bench_step_criteria)")
    args = p.parse_args(argv)
    from breakups.atomic import atomic_path

    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        p.error(f"--variants: unknown {', '.join(unknown)} (allowed: {', '.join(VARIANTS)})")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for seed in _seeds(args.seeds):
        for variant in variants:
            rows.append(run_one(variant, seed, args.n, out))
            r = rows[-1]
            print(f"{variant} seed {seed}: {r['sph_steps']} SPH steps ({100 * r['stress_share']:.0f} % stress), "
                  f"SPH {r['sph_wall_s']:.1f} s, M_lr {r['m_lr']:.4f}, M_lf {r['m_lf']:.4g}, q {r['q']:.2f}",
                  flush=True)
            with atomic_path(out / "results.csv") as tmp, open(tmp, "w", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=list(rows[0]))
                w.writeheader()
                w.writerows(rows)
    print(report(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
