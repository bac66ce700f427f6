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

After the runs, the figures of the paper are drawn from the finished ones: DIR/fig4.png (M_lr,
M_lf and q against Q_eff/Q*_D, ``fits.derive.plot_summary``) and DIR/fig1_phi<angle>.png per
impact angle (the SFDs per projectile size, ``fits.derive.plot_grid_sfds``). ``--reference-data
FOLDER`` overplots the paper's digitised Fig. 4 points (FOLDER/sevecek2017_Fig4_*.dat) and the
Durda et al. (2007) SFDs (FOLDER/durda2007_sfd/*.sfd) where the folder holds them;
``--plot-only`` redraws the figures of an existing sweep in DIR without running anything.
``--compare-forms`` prints, for the finished runs in DIR, the paper's forms (Eqs. 21, 23, 24)
next to alternative forms with free coefficients: RMS, AIC, BIC and their differences to the
paper's (``fits.derive.compare_forms``); it runs and draws nothing (add ``--plot-only`` to
redraw the figures too). ``--report`` prints the table of runs in DIR and the coefficients
refitted to them next to the paper's, as Markdown for the docs; it runs and draws nothing.
``--against DIR2`` names a sweep of the same scenes at another resolution (runs matched by
name): ``--report`` then adds how each run's M_lr, M_lf and q move from DIR to DIR2, and
fig4.png draws DIR2's runs as stars joined to ours, the resolution error bars. A sweep
directory that holds only its summary.csv and grid.toml (as docs/grids/ does) gets fig4.png
only: Fig. 1 needs the runs' catalogs.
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
    p.add_argument("--plot-only", action="store_true", help="only redraw the figures of the sweep in DIR")
    p.add_argument("--compare-forms", action="store_true",
                   help="print the paper's and alternative forms fitted to the finished runs in DIR (runs nothing)")
    p.add_argument("--report", action="store_true",
                   help="print the runs in DIR and the coefficients refitted to them as Markdown (runs nothing)")
    p.add_argument("--reference-data", metavar="FOLDER",
                   help="folder with sevecek2017_Fig4_*.dat and durda2007_sfd/ to overplot")
    p.add_argument("--against", metavar="DIR2",
                   help="a sweep of the same scenes at another resolution: --report adds how each run moves "
                        "to it, fig4.png draws its runs joined to ours (the resolution error bars)")
    p.set_defaults(func=run)


def _summary_path(directory, option="--out"):
    """DIR/summary.csv of a sweep directory, or a one-line FileNotFoundError naming the option."""
    from pathlib import Path

    summary = Path(directory) / "summary.csv"
    if not summary.is_file():
        raise FileNotFoundError(f"{option}: {summary} not found (not a sweep directory)")
    return summary


def plot(directory, reference=None, against=None) -> list:
    """Draw DIR/fig4.png (with ``against``, a sweep directory of the same scenes at another
    resolution, its runs joined to ours) and DIR/fig1_phi<angle>.png of a sweep's finished runs;
    Fig. 1 needs the runs' catalogs, and a summary without them gets fig4.png only. Returns the paths."""
    from pathlib import Path

    import numpy as np

    from breakups.summary import read_summary
    from fits.derive import plot_grid_sfds, plot_summary

    directory = Path(directory)
    summary = _summary_path(directory)
    s = read_summary(summary)
    done = s["status"] == "done"
    if not done.any():
        print(f"no finished run in {summary}: no figures drawn")
        return []
    digitised = durda = None
    if reference is not None:
        reference = Path(reference)
        if not reference.is_dir():
            raise FileNotFoundError(f"--reference-data: folder {reference} does not exist")
        if (reference / "sevecek2017_Fig4_Mlr.dat").is_file():
            digitised = reference
        if (reference / "durda2007_sfd").is_dir():
            from collisional.family_data import load_sfd_library

            durda = load_sfd_library(reference / "durda2007_sfd")
    paths = [directory / "fig4.png"]
    distances = plot_summary(summary, paths[0], digitised=digitised,
                             against=None if against is None else _summary_path(against, "--against"))
    for name, value in distances.items():
        print(f"fig4: distance of our {name} to the paper's digitised points: {value:.3f}")
    lost = [n for n in s["name"][done] if not (directory / "runs" / n / "catalog.h5").is_file()]
    if lost:
        print(f"fig1 not drawn: {len(lost)} finished run(s) have no catalog, e.g. "
              f"{directory / 'runs' / lost[0] / 'catalog.h5'}")
    for phi in ([] if lost else np.unique(s["phi"][done])):
        paths.append(directory / f"fig1_phi{phi:g}.png")
        plot_grid_sfds(directory, paths[-1], durda, phi=phi)
    print("figures: " + ", ".join(str(p) for p in paths))
    return paths


def compare(directory) -> list:
    """Print the comparison of the paper's and the alternative forms on the finished runs of the
    sweep in DIR (``fits.derive.compare_forms``); a quantity with too few runs gets a line saying
    so. Returns the fits."""
    from fits.derive import compare_forms, format_comparison

    summary = _summary_path(directory)
    fits, skipped = [], []
    for quantity in ("m_lr", "m_lf", "q"):
        try:
            fits += compare_forms(summary, quantities=(quantity,))
        except ValueError as exc:
            skipped.append(f"not compared: {exc}")
    if fits:
        print(f"forms fitted to {summary} (fits.derive.compare_forms):")
        print(format_comparison(fits))
    for line in dict.fromkeys(skipped):  # a summary with too few runs says so once
        print(line)
    return fits


def report(directory, against=None) -> str:
    """Print the runs of the sweep in DIR and, with 4 or more finished, the coefficients of Eqs.
    (21), (23), (24) refitted to them next to the paper's (``fits.derive.runs_table``,
    ``coefficient_table``), as Markdown; with ``against`` (a sweep directory of the same scenes at
    another resolution), how the runs in both move to it (``fits.derive.resolution_table``).
    Returns the text."""
    import warnings

    from scipy.optimize import OptimizeWarning

    from fits.derive import coefficient_table, derive_from_summary, resolution_table, runs_table

    summary = _summary_path(directory)
    parts = [f"Runs of {summary}:", "", runs_table(summary), ""]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OptimizeWarning)  # no covariance: the errors then read inf
            derived = derive_from_summary(summary)
    except ValueError as exc:
        parts.append(f"not refitted: {exc}")
    else:
        parts += ["Coefficients refitted to the finished runs (fits.derive.derive_from_summary):", "",
                  coefficient_table(derived)]
    if against is not None:
        parts += ["", resolution_table(summary, _summary_path(against, "--against"))]
    text = "\n".join(parts)
    print(text)
    return text


def run(args) -> int:
    from sph.sweep import SweepGrid, sweep

    if args.plot_only or args.compare_forms or args.report:
        if args.report:
            report(args.out, args.against)
        if args.compare_forms:
            compare(args.out)
        if args.plot_only:
            plot(args.out, args.reference_data, args.against)
        return 0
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
    plot(result.directory, args.reference_data, args.against)
    return 1 if failed else 0
