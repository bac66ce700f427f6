"""``breakups evolve CONFIG.toml``: run the Monte-Carlo collisional model of a TOML config."""
from __future__ import annotations

import sys


def register(subparsers) -> None:
    p = subparsers.add_parser("evolve", help="evolve populations with the Monte-Carlo collisional model",
                              description="Run the Boltzmann-style Monte-Carlo collisional model described by a TOML "
                                          "config (format: README.md, 'Collisional model'); write HDF5; report the "
                                          "final SFDs, their scatter across seeds and the distance to observed SFDs.")
    p.add_argument("config", help="TOML config file (e.g. examples/main_belt_flora.toml)")
    p.add_argument("--seeds", help="comma-separated seeds (overrides the config), e.g. 1,2,3")
    p.add_argument("--n-seeds", type=int, help="run seeds 1..N (overrides the config)")
    p.add_argument("--output", help="HDF5 output file (overrides run.output)")
    p.add_argument("--plot", metavar="FILE.png", help="plot the SFDs at the config's [plot] times against the observed SFDs")
    p.add_argument("--no-progress", action="store_true", help="no progress line")
    p.add_argument("--no-resume", action="store_true", help="recompute seeds already in the output file")
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="run the seeds in N worker processes (0: one per core; results do not depend on N)")
    p.set_defaults(func=_run)


def _run(args) -> int:
    import numpy as np

    from collisional.config import load_config, spec_summary
    from collisional.driver import evolve
    from collisional.evolution import YEAR

    from breakups.atomic import figure_format

    cfg = load_config(args.config)
    if args.plot or cfg.plot.get("file"):
        figure_format(args.plot or cfg.plot.get("file"))  # an unknown suffix fails before the run, not after
    seeds = None
    if args.seeds:
        try:
            seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
        except ValueError:
            raise ValueError(f"--seeds must be comma-separated integers, got {args.seeds!r}") from None
    elif args.n_seeds is not None:
        if args.n_seeds < 1:
            raise ValueError("--n-seeds must be >= 1")
        seeds = list(range(1, args.n_seeds + 1))
    if seeds is not None:
        cfg.seeds = seeds
    print(spec_summary(cfg))
    try:
        run = evolve(cfg, output=args.output, progress=not args.no_progress, resume=not args.no_resume, jobs=args.jobs)
    except RuntimeError as exc:      # the engine's diagnosis (step size, mass budget, max_steps); finished seeds are written
        print(f"breakups evolve: error: {exc}", file=sys.stderr)
        return 2
    print(run.summary())
    out = args.output or cfg.output
    if out:
        print(f"written: {out}")
    for pop in cfg.spec.populations:
        if pop.observed is None:
            continue
        D = cfg.scatter_diameters
        obs = np.exp(np.interp(np.log(D), np.log(pop.observed.diameter[::-1]), np.log(pop.observed.number[::-1]),
                               left=np.nan, right=np.nan))
        sc = run.scatter(pop.name, "final", D)
        cells = [f"{d / 1e3:g} km: model/observed = {m / o:.3f}" if np.isfinite(o) and o > 0 else f"{d / 1e3:g} km: n/a"
                 for d, m, o in zip(D, sc["mean"], obs)]
        print(f"{pop.name} vs {pop.observed.source}: " + "; ".join(cells))
    plot_file = args.plot or cfg.plot.get("file")
    if plot_file:
        from collisional.plotting import plot_sfds
        times = [t for t in cfg.plot.get("times", [])]
        from collisional.config import quantity
        tsec = [quantity(t, "yr", "plot.times") * YEAR for t in times] or None
        plot_sfds(run, times=tsec, observed={p.name: p.observed for p in cfg.spec.populations if p.observed is not None},
                  path=plot_file)
        print(f"plot: {plot_file}")
    return 0
