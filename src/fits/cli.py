"""``breakups relations``: a parametric relation on the paper's grid of impacts.

Prints, for D_pb = 10 km and every (d_proj, v_imp, phi) of Section 3 of Sevecek et al. (2017),
Q/Q*_D, Q_eff/Q*_D, M_lr/M_tot, M_lf/M_tot and q, and plots the relation against its
abscissa, one curve per speed, like the paper's Fig. 4.
"""
from __future__ import annotations

import argparse

#: The grid of Section 3: projectile diameters [m], speeds [m/s], angles [deg].
PAPER_D_PROJ = (293.0, 464.0, 736.0, 1166.0, 1848.0)
PAPER_V_IMP = (3e3, 4e3, 5e3, 6e3, 7e3)
PAPER_PHI = (15.0, 30.0, 45.0, 60.0, 75.0)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "relations", help="tabulate and plot a parametric relation on the paper's grid of impacts",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--relation", default="sevecek2017", help="relation name (default: sevecek2017); "
                   "see fits.relations.available()")
    p.add_argument("--d-pb", type=float, default=10.0, metavar="KM", help="parent-body diameter [km] (default 10)")
    p.add_argument("--law", default="benz_asphaug_1999", help="Q*_D law name (default: benz_asphaug_1999)")
    p.add_argument("--plot", metavar="PNG", default="relations.png", help="write the Fig. 4-like plot here "
                   "(default relations.png; '' for none)")
    p.add_argument("--csv", metavar="FILE", help="also write the table as CSV")
    p.set_defaults(func=run)


def grid_table(relation, D_pb=1e4, law="benz_asphaug_1999"):
    """Rows (d_proj [m], v_imp [m/s], phi [deg], Q/Q*_D, Q_eff/Q*_D, M_lr, M_lf, q) on the paper's grid."""
    import numpy as np

    import fits

    d, v, phi = (a.ravel() for a in np.meshgrid(PAPER_D_PROJ, PAPER_V_IMP, PAPER_PHI, indexing="ij"))
    qstar = fits.qd_star(D_pb, law)
    x_q = fits.impact_energy(D_pb, d, v) / qstar
    x_eff = fits.effective_impact_energy(D_pb, d, v, phi) / qstar
    x = x_eff if relation.abscissa == "Q_eff/Q*_D" else x_q
    return np.column_stack([d, v, phi, x_q, x_eff, relation.largest_remnant(x, v),
                            relation.largest_fragment(x, v), relation.slope(x, v)])


def plot_relation(relation, path, table=None) -> None:
    """Fig. 4-like panels (q, c, M_lr, M_lf against the relation's abscissa), one curve per speed,
    written to ``path`` atomically in the format of its suffix (:func:`breakups.atomic.save_figure`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from breakups.plotting import log_axes

    x = np.logspace(-2, np.log10(20.0), 300)
    panels = [("slope", "q"), ("constant", "c"), ("largest_remnant", "M_lr / M_tot"),
              ("largest_fragment", "M_lf / M_tot")]
    if not relation.has_constant:
        panels.pop(1)
    fig, axes = plt.subplots(len(panels), 1, figsize=(6.5, 2.4 * len(panels)), sharex=True)
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(PAPER_V_IMP)))
    col = 4 if relation.abscissa == "Q_eff/Q*_D" else 3
    for ax, (method, label) in zip(axes, panels):
        extrapolated = False
        for v, colour in zip(PAPER_V_IMP, colours):
            y = np.asarray(getattr(relation, method)(x, v), float)
            if method == "largest_remnant":  # dotted where the relation has no largest remnant
                lr = relation.has_largest_remnant(x, v)
                extrapolated |= not np.all(lr)
                ax.plot(x, np.where(lr, np.nan, y), ":", color=colour, lw=1.0)
                y = np.where(lr, y, np.nan)
            ax.plot(x, y, color=colour, label=f"{v / 1e3:g} km/s")
            if table is not None and method != "constant":
                rows = table[table[:, 1] == v]
                y = rows[:, {"slope": 7, "largest_remnant": 5, "largest_fragment": 6}[method]]
                ax.plot(rows[:, col], y, "x", color=colour, ms=4)
        log_axes(ax, "xy" if method.startswith("largest") else "x")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if extrapolated:
            ax.legend(handles=[ax.plot([], [], ":", color="0.4")[0]], fontsize=7, loc="lower left",
                      labels=["dotted: no largest remnant (M_lr <= M_lf)"])
    axes[0].legend(fontsize=7, ncol=5, loc="lower center")
    axes[0].set_title(f"{relation.name}: curves per speed, crosses at the paper's grid (D_pb = 10 km)", fontsize=9)
    axes[-1].set_xlabel(relation.abscissa)
    fig.tight_layout()
    from breakups.atomic import save_figure

    save_figure(fig, path, dpi=120)


def run(args) -> int:
    import numpy as np

    from breakups import __version__
    from breakups.atomic import atomic_path, figure_format
    from fits import relations

    relation = relations.get(args.relation)
    if args.plot:
        figure_format(args.plot)  # an unknown suffix fails before the table is printed
    if not (args.d_pb > 0 and np.isfinite(args.d_pb)):
        raise ValueError(f"--d-pb must be finite and > 0 km, got {args.d_pb}")
    table = grid_table(relation, args.d_pb * 1e3, args.law)
    header = f"{'d_proj[km]':>10} {'v[km/s]':>7} {'phi[deg]':>8} {'Q/Q*D':>9} {'Qeff/Q*D':>9} " \
             f"{'M_lr/M_tot':>10} {'M_lf/M_tot':>10} {'q':>7}"
    print(f"# relation {relation.name} (x = {relation.abscissa}), D_pb = {args.d_pb:g} km, Q*_D law {args.law}")
    print(header)
    for d, v, phi, xq, xe, lr, lf, q in table:
        print(f"{d / 1e3:10.3f} {v / 1e3:7.1f} {phi:8.0f} {xq:9.4f} {xe:9.4f} {lr:10.4f} {lf:10.5f} {q:7.3f}")
    if args.csv:
        provenance = (f"# breakups {__version__} relations: relation={relation!r} law={args.law} "
                      f"D_pb_km={args.d_pb:g}\n")
        with atomic_path(args.csv) as tmp:
            np.savetxt(tmp, np.column_stack([table[:, 0] / 1e3, table[:, 1] / 1e3, table[:, 2:]]), delimiter=",",
                       header="d_proj_km,v_imp_kms,phi_deg,Q_over_QD,Qeff_over_QD,Mlr_over_Mtot,Mlf_over_Mtot,q",
                       comments=provenance)
        print(f"# table written to {args.csv}")
    if args.plot:
        plot_relation(relation, args.plot, table)
        print(f"# plot written to {args.plot}")
    return 0
