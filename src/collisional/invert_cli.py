"""``breakups invert``: the parent-body diameter of a family from its observed SFD.

Fits a library of simulated SFDs (a folder of Durda-style .sfd files, scaled by a continuous
factor f) or a parametric relation (fits.relations) to the observed SFD above the completeness
limit, ranks the runs, gives D_pb with an interval and writes a PNG of observed versus best
model SFDs. OBSERVED is a cumulative table (D [km], N(>=D): Boulder .hc), a PDS family member
table or a 'number,H' CSV (with --albedo), or an 'asteroid_number,family_name' member list
(with --family, --h-table and --albedo).

Interlopers (members larger than the named parent's largest remnant; fragments above a break at
the top of the SFD) are removed before the fit unless --no-interlopers; the result with every
member is printed too. Several libraries (comma-separated) are each fitted; the first gives the
plot. --sensitivity adds a table of D_pb against albedo, completeness limit and library.
"""
from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "invert", help="parent-body diameter of a family: fit scaled simulated SFDs or a relation",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("observed", metavar="OBSERVED", help="observed family: SFD table, member table or member list")
    p.add_argument("--library", required=True, metavar="PATH_OR_RELATION[,...]",
                   help="folder of simulated .sfd files (e.g. durda2007_sfd) or a relation name "
                   "(sevecek2017, morbidelli2009); several, comma-separated, are fitted one by one")
    p.add_argument("--completeness", default="auto", metavar="KM|auto",
                   help="diameter [km] above which the observed SFD is complete; auto (default): where the "
                   "observed differential SFD rolls over (upper edge of its fullest bin, 10 per decade)")
    p.add_argument("--no-interlopers", action="store_true",
                   help="keep every member (default: remove the interlopers, and show both results)")
    p.add_argument("--largest-remnant", type=int, metavar="NUMBER",
                   help="asteroid number of the family's largest remnant (default: its lowest-numbered member)")
    p.add_argument("--interloper-p", type=float, default=1e-4, metavar="P",
                   help="p-value below which fragments above a break at the top of the SFD are interlopers "
                   "(default 1e-4)")
    p.add_argument("--sensitivity", action="store_true",
                   help="also fit every library at p_V = 0.15-0.30 and at 1-2.5 times the completeness limit, "
                   "with and without interlopers, and print the table")
    p.add_argument("--sensitivity-plot", metavar="PNG", help="with --sensitivity: plot D_pb against p_V and completeness")
    p.add_argument("--method", choices=("scaling", "poisson"), default="scaling",
                   help="scaling: log N(>=D) misfit (Durda et al. 2007); poisson: counts likelihood "
                   "(adds a profile-likelihood interval). Default: scaling")
    p.add_argument("--runs", metavar="NAMES", help="comma-separated run names to use (default: all)")
    p.add_argument("--d-pb-range", nargs=2, type=float, metavar=("MIN_KM", "MAX_KM"),
                   help="D_pb search range [km] (default: (sum D^3)^(1/3) of the members, times 0.9 ... 20)")
    p.add_argument("--bootstrap", type=int, default=200, metavar="N",
                   help="bootstrap replicates over the observed members (default 200; 0 = none, poisson only)")
    p.add_argument("--confidence", type=float, default=0.68, help="interval probability (default 0.68)")
    p.add_argument("--interval", choices=("auto", "bootstrap", "profile"), default="auto",
                   help="reported interval: bootstrap, profile likelihood (poisson only), or auto = bootstrap "
                   "when --bootstrap > 0, else profile (default)")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    p.add_argument("--points", default="observed",
                   help="scaling misfit points: 'observed' diameters (default) or N per decade")
    p.add_argument("--sigma", type=float, default=0.1, help="scale of the scaling misfit [dex] (default 0.1)")
    p.add_argument("--bins-per-decade", type=float, default=10.0, help="Poisson likelihood bins (default 10)")
    p.add_argument("--format", default="auto", choices=("auto", "sfd", "log", "pds", "h-csv", "members"),
                   help="format of OBSERVED (default: guessed from its first line)")
    p.add_argument("--albedo", type=float, help="geometric albedo p_V for H -> D (member tables and lists)")
    p.add_argument("--family", help="family name in an asteroid_number,family_name member list (e.g. Karin)")
    p.add_argument("--h-table", metavar="FILE", help="absolute magnitudes to join a member list with "
                   "('number,H' CSV or PDS member table)")
    p.add_argument("--missing", choices=("error", "drop"), default="error",
                   help="members without H in --h-table: error (default) or drop them")
    p.add_argument("--top", type=int, default=10, help="ranked runs to print (default 10)")
    p.add_argument("--plot", metavar="PNG", help="write the observed-vs-model plot here "
                   "(default invert_<OBSERVED stem>.png; '' for none)")
    p.add_argument("--json", metavar="FILE", help="also write the full result (all runs, inputs, version) as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(func=run)


def run(args) -> int:
    from breakups.progress import Progress
    from collisional.family_data import ObservedMembers, load_observed_members
    from collisional.interlopers import find_interlopers
    from collisional.inverse import invert
    from collisional.sensitivity import rollover_diameter

    from breakups.atomic import figure_format

    for fig_path in (args.plot, args.sensitivity_plot):
        if fig_path:
            figure_format(fig_path)  # an unknown suffix fails before the fits, not after
    points = args.points if args.points == "observed" else _int(args.points, "--points")
    observed = load_observed_members(args.observed, format=args.format, albedo=args.albedo, family=args.family,
                                     h_table=args.h_table, missing=args.missing)
    libraries = [x.strip() for x in args.library.split(",") if x.strip()]
    if not libraries:
        raise ValueError("--library names no library")
    if args.completeness == "auto":
        diameters = observed.diameter if isinstance(observed, ObservedMembers) else None
        if diameters is None:
            raise ValueError("--completeness auto needs a list of members; give --completeness KM for a cumulative table")
        completeness = rollover_diameter(diameters)
        print(f"completeness limit {completeness / 1e3:.3g} km: where the observed differential SFD rolls over "
              "(--completeness auto)")
    else:
        completeness = _positive_km(args.completeness) * 1e3
    runs = [r.strip() for r in args.runs.split(",") if r.strip()] if args.runs else None
    d_range = tuple(v * 1e3 for v in args.d_pb_range) if args.d_pb_range else None
    largest = "lowest-numbered" if args.largest_remnant is None else args.largest_remnant
    report = None if args.no_interlopers else find_interlopers(observed, completeness, largest_remnant=largest,
                                                                   p_value=args.interloper_p)
    options = dict(method=args.method, runs=runs, d_pb_range=d_range, n_bootstrap=args.bootstrap,
                   confidence=args.confidence, seed=args.seed, points=points, sigma=args.sigma,
                   bins_per_decade=args.bins_per_decade, interval=args.interval)

    def fit(use, library):
        with Progress(total=max(args.bootstrap, 1), label="bootstrap", unit="replicates",
                      enabled=not args.quiet and args.bootstrap > 0) as bar:
            return invert(use, library, completeness, progress=bar, **options)

    if report is not None:
        print(report.summary())
    cleaned = report is not None and report.flagged
    results, all_members = [], []
    for k, library in enumerate(libraries):
        result = fit(report.kept if cleaned else observed, library)
        results.append(result)
        if k == 0:
            if cleaned:
                print("with the interlopers removed:")
            print(result.summary(top=args.top))
            resolved = result.model(0).curve.resolved_min
            if resolved > result.completeness:
                print(f"  note: the best run is resolved only down to {resolved / 1e3:.3g} km at this scale; below "
                      f"it (down to the completeness {result.completeness / 1e3:g} km) the model is extrapolated")
            if result.best.at_bound:
                print("  note: the best D_pb lies at the edge of the search range: widen --d-pb-range")
        all_members.append(fit(observed, library) if cleaned else result)
    if report is not None:
        print("D_pb by library (interlopers removed | every member):" if cleaned else
              "D_pb by library (no interlopers flagged):")
    else:
        print("D_pb by library (interloper rules switched off):")
    for res, every in zip(results, all_members):
        line = f"  {res.library}: {_d_pb_text(res)}"
        if cleaned:
            line += f" | {_d_pb_text(every)}"
        print(line)
        if res is not results[0]:  # the first library's warnings are in its summary above
            for w in res.warnings:
                print(f"    warning: {w}")
    rows = []
    if args.sensitivity:
        rows = _sensitivity(args, observed, completeness, libraries, largest, options)
    plot = args.plot if args.plot is not None else f"invert_{Path(args.observed).stem}.png"
    if plot:
        print(f"  plot: {results[0].plot(plot)}")
    if args.json:
        extra = {"interlopers": None if report is None else report.to_dict(),
                 "with_every_member": all_members[0].to_dict() if cleaned else None,
                 "libraries": [{"library": r.library, "interlopers_removed": bool(cleaned), "d_pb_m": r.d_pb,
                                "interval_m": list(r.interval), "best_run": r.best.name,
                                "every_member": {"d_pb_m": a.d_pb, "interval_m": list(a.interval),
                                                 "best_run": a.best.name}}
                               for r, a in zip(results, all_members)],
                 "sensitivity": [r.to_dict() for r in rows] or None,
                 "cli": {"completeness_km": completeness / 1e3, "completeness_auto": args.completeness == "auto",
                         "albedo": args.albedo, "family": args.family, "h_table": args.h_table,
                         "largest_remnant": args.largest_remnant, "interloper_p": args.interloper_p}}
        print(f"  result: {results[0].write_json(args.json, extra=extra)}")
    return 0


def _d_pb_text(result) -> str:
    lo, hi = result.interval
    return (f"D_pb = {result.d_pb / 1e3:.4g} km [{lo / 1e3:.4g}, {hi / 1e3:.4g}] ({result.best.name}, "
            f"{int(round(result.observed.number[-1]))} members)")


def _sensitivity(args, observed, completeness, libraries, largest, options):
    from collisional.family_data import ObservedMembers
    from collisional.sensitivity import format_table, plot_sensitivity, sensitivity

    if not isinstance(observed, ObservedMembers) or args.albedo is None:
        raise ValueError("--sensitivity needs members given by H (a member table or list with --albedo)")
    rows = sensitivity(observed, args.albedo, completeness, libraries,
                       completenesses=[completeness * f for f in (1.0, 1.26, 1.58, 2.0, 2.51)],
                       largest_remnant=largest, p_value=args.interloper_p, **options)
    print("sensitivity of D_pb (albedo rows: completeness fixed in H; completeness rows: p_V = "
          f"{args.albedo:g}):")
    print(format_table(rows))
    if args.sensitivity_plot:
        print(f"  sensitivity plot: {plot_sensitivity(rows, args.albedo, completeness, args.sensitivity_plot)}")
    return rows


def _positive_km(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"--completeness must be a diameter in km or 'auto', got {text!r}") from None
    if not value > 0:
        raise ValueError(f"--completeness must be > 0 km, got {value:g}")
    return value


def _int(text: str, name: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"{name} must be 'observed' or an integer number of points per decade, got {text!r}") from None
