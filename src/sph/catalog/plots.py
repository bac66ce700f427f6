"""Figures of a fragment catalog: the cumulative SFD with its fits, the ejection speeds (Fig. 2)
and the directions in the impact plane (Fig. 3) of Sevecek et al. (2017).

Each ``*_figure`` function returns an open matplotlib Figure; each ``plot_*`` writes one as a PNG
(atomically). Log axes are labelled by :func:`breakups.plotting.log_axes`.

A fit of the SFD is drawn only over its window (:meth:`Catalog.fit_window`) and only when it is
sound (:func:`fit_problem`); otherwise the legend says why it is left out.
"""
from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

#: Sound fits have every cumulative slope q (N(>D) ~ D^q) strictly inside this range: the slopes
#: of the paper's Fig. 4 and of Eq. (21) lie within it; one outside it has fitted a few
#: points at the resolution limit or a bend off the data, not the SFD.
SLOPE_RANGE = (-8.0, -1.0)
#: ... and a 1-sigma error of each slope at most this.
MAX_SLOPE_ERROR = 1.0
#: ... and at least this many SFD points in the window per fitted parameter (2 for Eq. 15,
#: 4 for Eqs. 16-17 with k fixed).
POINTS_PER_PARAMETER = 3

_NAMES = {"power_law": "Eq. (15)", "two_slope": "Eqs. (16-17)"}


def fit_problem(fit, window=None) -> str | None:
    """Why ``fit`` (an entry of :meth:`Catalog.fits`) is not sound, or None when it is.

    Sound: the fit converged (the entry is not the string of a failure), its parameters and
    errors are finite, every slope lies strictly inside :data:`SLOPE_RANGE` with a 1-sigma error
    of at most :data:`MAX_SLOPE_ERROR`, the window holds :data:`POINTS_PER_PARAMETER` SFD points
    per parameter, and a two-slope fit bends (D0) inside ``window`` = (d_min, d_max) [m]."""
    from fits.sfd import PowerLawFit

    if isinstance(fit, str):
        return fit
    values = vars(fit)
    bad = [k for k, v in values.items() if not math.isfinite(v)]
    if bad:
        return f"{', '.join(bad)} not finite"
    power_law = isinstance(fit, PowerLawFit)
    lo, hi = SLOPE_RANGE
    for name in ("q",) if power_law else ("q1", "q2"):
        q, err = values[name], values[name + "_err"]
        if not lo < q < hi:
            return f"{name} = {q:.3g} outside [{lo:g}, {hi:g}]"
        if err > MAX_SLOPE_ERROR:
            return f"{name} = {q:.2f} +/- {err:.2g}, error above {MAX_SLOPE_ERROR:g}"
    need = POINTS_PER_PARAMETER * (2 if power_law else 4)
    if fit.n_points < need:
        return f"{fit.n_points} SFD points in the window, {need} needed"
    if not power_law and window is not None and not window[0] <= fit.D0 <= window[1]:
        return (f"bend D0 = {fit.D0 / 1e3:.3g} km outside the window "
                f"{window[0] / 1e3:.3g}-{window[1] / 1e3:.3g} km")
    return None


def sfd_figure(catalog):
    """The cumulative SFD N(>=D) with the largest remnant marked and the sound fits over their window."""
    from breakups.plotting import log_axes

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    sfd = catalog.sfd()
    ax.step(sfd.diameter / 1e3, sfd.number, where="post", color="k", lw=1.2, label="fragments")
    if catalog.largest_remnant_exists:
        ax.plot(catalog.diameter[0] / 1e3, 1, "o", color="tab:red", label="largest remnant (not fitted)")
    window = catalog.fit_window()
    for name, fit in catalog.fits().items():
        why = fit_problem(fit, window)
        if why is not None:
            label = textwrap.fill(f"{_NAMES[name]} fit left out: {why}", 55)
            ax.plot([], [], ls="none", label=label)
            continue
        d = np.geomspace(*window, 100)  # the window both fits were made over
        if name == "power_law":
            ax.plot(d / 1e3, fit(d), "--", color="tab:blue", label=f"{_NAMES[name]}: q = {fit.q:.2f} +/- "
                    f"{fit.q_err:.2f}, {window[0] / 1e3:.2g}-{window[1] / 1e3:.2g} km")
        else:
            ax.plot(d / 1e3, fit(d), ":", color="tab:green", lw=1.5,
                    label=f"{_NAMES[name]}: q1 = {fit.q1:.2f}, q2 = {fit.q2:.2f}, D0 = {fit.D0 / 1e3:.2g} km")
    log_axes(ax)
    ax.set_xlabel("D [km]")
    ax.set_ylabel("N(>D)")
    lr = (f"M_lr/M_tot = {catalog.largest_remnant_fraction:.3g}" if catalog.largest_remnant_exists
          else "no largest remnant")
    ax.set_title(f"{catalog.n_fragments} fragments, {lr}", fontsize=9)
    ax.legend(fontsize=7)
    return fig


def speeds_figure(catalog):
    """The histogram of ejection speeds (Fig. 2), barycentric, largest remnant and outliers left out."""
    from breakups.plotting import log_axes

    plt = _pyplot()
    edges, counts = catalog.speed_histogram()
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    ax.stairs(counts, edges, color="k")
    v_esc = catalog.meta.get("v_esc")
    if v_esc:
        ax.axvline(v_esc, color="tab:red", ls="--", label=f"v_esc = {v_esc:.3g} m/s")
    ax.plot([], [], ls="none", label=f"left out: {_left_out(catalog)}")
    ax.legend(fontsize=8, loc="upper left")  # the slow end is empty: ejecta leave near v_esc and faster
    log_axes(ax, "x")
    ax.set_xlabel("v_ej [m/s]")
    ax.set_ylabel("dN (fragments per bin)")
    ax.set_title("ejection speeds in the barycentric frame (Fig. 2)", fontsize=9)
    return fig


def angles_figure(catalog):
    """The polar histogram of the velocity directions in the impact plane (Fig. 3)."""
    plt = _pyplot()
    edges, counts = catalog.angle_histogram()
    fig = plt.figure(figsize=(4.8, 4.8))
    ax = fig.add_subplot(projection="polar")
    ax.bar(np.radians(edges[:-1]), counts, width=np.radians(np.diff(edges)), align="edge",
           color="tab:blue", edgecolor="k", lw=0.3)
    ax.set_xlabel("direction in the impact plane [deg] (180 deg: the projectile's velocity)", fontsize=9)
    ax.set_ylabel(f"fragments per {catalog.settings.angle_bin:g} deg bin", labelpad=28, fontsize=9)
    ax.set_title(f"velocity directions; left out: {_left_out(catalog)}", fontsize=9)
    return fig


def _left_out(catalog) -> str:
    """The bodies the speed and angle histograms leave out."""
    n_out = catalog.ejection_speeds(with_outliers=True).size - catalog.ejection_speeds().size
    lr = "the largest remnant, " if catalog.largest_remnant_exists else ""
    return f"{lr}{n_out} above {catalog.settings.v_cut:g} m/s"


def plot_sfd(catalog, path) -> Path:
    """PNG of :func:`sfd_figure`."""
    return _save(sfd_figure(catalog), path)


def plot_speeds(catalog, path) -> Path:
    """PNG of :func:`speeds_figure`."""
    return _save(speeds_figure(catalog), path)


def plot_angles(catalog, path) -> Path:
    """PNG of :func:`angles_figure`."""
    return _save(angles_figure(catalog), path)


def plot_all(catalog, prefix) -> list[Path]:
    """The three PNGs: <prefix>_sfd.png, <prefix>_speeds.png, <prefix>_angles.png."""
    prefix = str(prefix)
    return [plot_sfd(catalog, prefix + "_sfd.png"), plot_speeds(catalog, prefix + "_speeds.png"),
            plot_angles(catalog, prefix + "_angles.png")]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path) -> Path:
    from breakups.atomic import save_figure

    fig.tight_layout()
    return save_figure(fig, path, dpi=120)
