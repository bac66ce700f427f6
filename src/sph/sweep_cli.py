"""``breakups sweep``: a grid of impacts (``breakups impact`` per scene) on a process pool or Dask.

The grid file (TOML; lengths in km, speeds in km/s, angles in deg; unknown keys are errors):

    [grid]
    d_pb = 10                 # km
    d_proj = [0.293, 0.736]   # km; or q_ratio = [...] (Q/Q*_D) or q_eff_ratio = [...] (Q_eff/Q*_D)
    v_imp = [3, 5]            # km/s
    phi = [15, 45]            # deg
    [run]                     # optional; the defaults of breakups impact
    n_target = 1000
    preset = "fast"           # or "paper"
    seed = 1                  # also: n_impactor, t_handoff [s], dt [s], n_steps, contact_rule,
                              # collision_model

``--paper-grid`` uses the paper's 125 scenes (d = 0.293-1.848 km in 5 logarithmic steps,
v = 3-7 km/s, phi = 15-75 deg); a GRID file then gives only [run]. Each run gets a directory
DIR/runs/<name>/ as ``breakups impact`` writes it; DIR/summary.csv holds one row per run
(rewritten after every finished run); ``--resume`` skips finished runs, continues interrupted
ones from their checkpoints and retries failed ones.
"""
from __future__ import annotations

import argparse


def register(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="run a grid of impacts on a local process pool or a Dask cluster",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("grid", nargs="?", metavar="GRID.toml", help="the grid file (optional with --paper-grid)")
    p.add_argument("-o", "--out", required=True, metavar="DIR", help="output directory")
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=int, metavar="N",
                        help="worker processes of the local pool (default: one per core)")
    engine.add_argument("--scheduler", metavar="ADDRESS", help="run on this dask.distributed scheduler instead")
    p.add_argument("--resume", action="store_true", help="continue the sweep in DIR (finished runs are skipped)")
    p.add_argument("--paper-grid", action="store_true", help="the paper's 125 scenes")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from sph.sweep import SweepGrid, sweep

    if args.grid is None and not args.paper_grid:
        raise ValueError("give a grid file or --paper-grid")
    grid = SweepGrid.from_toml(args.grid, paper_grid=args.paper_grid) if args.grid else SweepGrid.paper()
    result = sweep(grid, args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                   progress=not args.no_progress)
    failed = [r for r in result.rows if r["status"] != "done"]
    print(f"{result.count('done')} of {len(result.rows)} runs done ({result.skipped} already finished), "
          f"{len(failed)} failed -> {result.directory / 'summary.csv'}")
    for r in failed:
        print(f"  {r['name']}: {r['diagnosis']}")
    return 1 if failed else 0
