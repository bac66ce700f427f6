"""How the parent-body diameter of a family depends on what goes into the inversion.

* :func:`rollover_diameter`: a default completeness limit, where the observed differential SFD
  rolls over: members are binned in log D (``bins_per_decade``, edges at integer multiples of
  1/bins_per_decade in log10 D [m]); the limit is the upper edge of the fullest bin, the smallest
  diameter down to which the counts per bin still grow towards small sizes.
* :func:`sensitivity`: D_pb and its interval for each library, albedo p_V and completeness limit,
  with and without the interlopers of :func:`collisional.interlopers.find_interlopers`. An albedo
  change rescales every diameter by sqrt(p_V,ref / p_V) and the completeness limit with them (the
  limit of a survey is a magnitude, fixed in H).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from collisional.family_data import ObservedMembers
from collisional.interlopers import find_interlopers
from collisional.inverse import invert
from fits.units import in_range, positive


def rollover_diameter(diameters, bins_per_decade: float = 10.0) -> float:
    """Diameter [m] where the differential SFD of ``diameters`` [m] rolls over (module docstring)."""
    d = np.atleast_1d(np.asarray(positive(diameters, "m", "diameters"), dtype=np.float64))
    bpd = float(in_range(bins_per_decade, "", "bins_per_decade", 1.0, 100.0))
    if d.size < 10:
        raise ValueError(f"a roll-over needs at least 10 members, got {d.size}")
    k = np.floor(np.log10(d) * bpd).astype(np.int64)
    lo = int(k.min())
    counts = np.bincount(k - lo)
    return float(10.0 ** ((lo + int(np.argmax(counts)) + 1) / bpd))


@dataclass(frozen=True)
class Row:
    """One inversion of the sensitivity table (lengths in m)."""

    library: str
    albedo: float
    completeness: float
    interlopers_removed: bool
    members: int
    d_pb: float
    interval: tuple
    best_run: str
    spread: tuple            # D_pb range of the 5 best runs

    def to_dict(self) -> dict:
        return {"library": self.library, "albedo": self.albedo, "completeness_m": self.completeness,
                "interlopers_removed": self.interlopers_removed, "members_above_completeness": self.members,
                "d_pb_m": self.d_pb, "interval_m": list(self.interval), "best_run": self.best_run,
                "d_pb_5_best_m": list(self.spread)}


def sensitivity(members: ObservedMembers, albedo: float, completeness: float, libraries, *,
                albedos=(0.15, 0.18, 0.21, 0.25, 0.30), completenesses=(), largest_remnant="lowest-numbered",
                p_value: float = 1e-4, **invert_options) -> list[Row]:
    """D_pb over libraries x (albedos at ``completeness``, completenesses at ``albedo``), with and
    without interloper removal.

    ``members``: diameters at the reference ``albedo``; ``completeness`` [m] at that albedo;
    ``libraries``: what :func:`collisional.invert` takes as ``library``; ``invert_options`` go to it.
    """
    albedo = float(in_range(albedo, "", "albedo", 1e-3, 1.0))
    completeness = float(positive(completeness, "m", "completeness"))
    cases = [(float(in_range(p, "", "albedos", 1e-3, 1.0)), completeness * math.sqrt(albedo / p)) for p in albedos]
    cases += [(albedo, float(positive(c, "m", "completenesses"))) for c in completenesses]
    cases = list(dict.fromkeys((p, round(c, 6)) for p, c in cases))  # the reference case once
    rows = []
    for library in libraries:
        for p, c in cases:
            scale = math.sqrt(albedo / p)
            obs = ObservedMembers(members.diameter * scale, members.number, members.source)
            kept = find_interlopers(obs, c, largest_remnant=largest_remnant, p_value=p_value).kept
            for removed, use in ((True, kept), (False, obs)):
                res = invert(use, library, c, **invert_options)
                near = [r.d_pb for r in res.ranked[:5]]
                rows.append(Row(res.library, p, c, removed, int(round(res.observed.number[-1])), res.d_pb,
                                tuple(res.interval), res.best.name, (min(near), max(near))))
    return rows


def format_table(rows) -> str:
    """The rows as a Markdown table (km)."""
    lines = ["| library | p_V | completeness [km] | interlopers | members | D_pb [km] | 68 % interval [km] "
             "| best run | 5 best runs [km] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.library} | {r.albedo:.2f} | {r.completeness / 1e3:.3g} | "
                     f"{'removed' if r.interlopers_removed else 'kept'} | {r.members} | {r.d_pb / 1e3:.1f} | "
                     f"{r.interval[0] / 1e3:.1f}-{r.interval[1] / 1e3:.1f} | {r.best_run} | "
                     f"{r.spread[0] / 1e3:.1f}-{r.spread[1] / 1e3:.1f} |")
    return "\n".join(lines)


#: Published Karin parent-body diameters [m]: Sevecek et al. (2017), Nesvorny et al. (2006),
#: Durda et al. (2007).
PUBLISHED_KARIN = (("Sevecek et al. 2017", 25e3), ("Nesvorny et al. 2006", 33e3), ("Durda et al. 2007", 60e3))


def plot_sensitivity(rows, albedo: float, completeness: float, path, published=PUBLISHED_KARIN):
    """PNG of D_pb against p_V (left) and the completeness limit (right), one colour per library
    (solid: interlopers removed, dashed: every member), with ``published`` values as lines."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from breakups.plotting import log_axes

    fig, axes = plt.subplots(1, 2, figsize=(9.6, 4.2), dpi=120, sharey=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    libraries = list(dict.fromkeys(r.library for r in rows))
    for k, lib in enumerate(libraries):
        for removed in (True, False):
            sel = [r for r in rows if r.library == lib and r.interlopers_removed == removed]
            by_albedo = sorted({(r.albedo, r) for r in sel if math.isclose(r.completeness * math.sqrt(r.albedo),
                                completeness * math.sqrt(albedo), rel_tol=1e-9)}, key=lambda t: t[0])
            by_c = sorted({(r.completeness, r) for r in sel if r.albedo == albedo}, key=lambda t: t[0])
            for ax, pts in ((axes[0], by_albedo), (axes[1], by_c)):
                x = np.array([t[0] for t in pts]) * (1.0 if ax is axes[0] else 1e-3)
                y = np.array([t[1].d_pb for t in pts]) / 1e3
                err = np.array([[t[1].d_pb - t[1].interval[0], t[1].interval[1] - t[1].d_pb] for t in pts]).T / 1e3
                err = np.maximum(err, 0.0)  # a percentile interval may miss the best fit
                ax.errorbar(x, y, yerr=err, color=colours[k % len(colours)], ls="-" if removed else "--",
                            marker="o" if removed else "x", ms=4, capsize=2, lw=1.2,
                            label=f"{Path(lib).name if '/' in lib else lib}" + ("" if removed else " (every member)"))
    for ax in axes:
        for name, d in published:
            ax.axhline(d / 1e3, color="0.4", ls=":", lw=1)
            ax.text(0.02, d / 1e3, f" {name}: {d / 1e3:g} km", fontsize=7,
                    va="bottom", transform=ax.get_yaxis_transform())
        ax.grid(True, alpha=0.25)
    axes[0].set_xlabel("geometric albedo p_V (completeness fixed in H)")
    axes[1].set_xlabel(f"completeness limit [km] (p_V = {albedo:g})")
    axes[0].set_ylabel("D_pb [km]")
    log_axes(axes[1], "x")
    axes[0].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    from breakups.atomic import save_figure

    return save_figure(fig, path)
