"""Plots of a run's cumulative SFDs at chosen times against observed SFDs."""
from __future__ import annotations

import numpy as np

from collisional.evolution import YEAR


def plot_sfds(run, *, populations=None, times=None, observed=None, path=None, title=None):
    """Cumulative SFDs N(>=D) of ``populations`` (default: all) at ``times`` (default: first,
    middle, last output; seconds or Quantities) for every seed (thin lines; the first seed
    thick), with ``observed`` ({population: fits.CumulativeSFD}) as black points.
    Returns the matplotlib Figure (still open); writes it to ``path`` if given (atomically, in the
    format of its suffix: :func:`breakups.atomic.save_figure`)."""
    import matplotlib
    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from breakups.plotting import log_axes

    pops = list(run.populations) if populations is None else list(populations)
    if times is None:
        idx = sorted({0, run.times.size // 2, run.times.size - 1})
    else:
        idx = [run.time_index(t) for t in times]
    observed = observed or {}
    fig, axes = plt.subplots(1, len(pops), figsize=(5.5 * len(pops), 4.5), squeeze=False)
    colours = plt.cm.viridis(np.linspace(0.0, 0.85, len(idx)))
    for ax, pop in zip(axes[0], pops):
        empty = {}
        for c, i in zip(colours, idx):
            for j, s in enumerate(run.seeds):
                d, N = run.sfd(pop, run.times[i], seed=s)
                if d.size == 0:
                    empty[f"{run.times[i] / YEAR / 1e6:.4g} Myr"] = None
                    continue
                ax.step(d / 1e3, N, where="post", color=c, lw=1.6 if j == 0 else 0.5, alpha=1.0 if j == 0 else 0.5,
                        label=f"{run.times[i] / YEAR / 1e6:.4g} Myr" if j == 0 else None)
        obs = observed.get(pop)
        if obs is not None:
            ax.plot(obs.diameter / 1e3, obs.number, "k.", ms=3, label="observed")
        if len(run.seeds) > 1:
            ax.plot([], [], color="0.5", lw=0.5, label=f"thin: the {len(run.seeds) - 1} other seeds")
        if empty:
            ax.plot([], [], ls="none", label="no bodies (not drawn) at " + ", ".join(empty))
        log_axes(ax)
        ax.set_xlabel("D [km]")
        ax.set_ylabel("N(>=D)")
        ax.set_title(pop if title is None else f"{title}: {pop}")
        ax.grid(True, which="both", alpha=0.2)
        ax.legend(fontsize=8)
    fig.tight_layout()
    if path is not None:
        from breakups.atomic import save_figure

        save_figure(fig, path, dpi=120, close=False)
    return fig
