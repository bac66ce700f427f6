"""Synthetic families aged by the collisional model, and the inversion with the ageing in the loop.

:func:`age_family` adds a synthetic family (:mod:`collisional.family`) as one more population to
a background run configuration (a TOML path or dict for :func:`collisional.evolve`, e.g.
``examples/main_belt_4gyr.toml``: the Boulder main belt, P_i = 2.86e-18 km^-2 yr^-1, 5.77 km/s
for every pair), with the Q*_D law, density and dynamical decay of the first background
population, and evolves both for ``age``. The family enters as its expected SFD binned on the
run's grid (:func:`family_bins`).

:func:`invert_aged` is the inversion with the ageing in the loop: for every library run and a
log grid of candidate D_pb, the synthetic family is aged and compared with the observed family
like with like: the aged bodies of each seed (:meth:`AgedFamily.members`, at their bins' mean
body mass) and the observed members are counted in the run's own size bins above completeness
(the last bin open above), and the misfit is the Poisson deviance of the observed counts against
the mean aged counts over ``seeds`` (as ``method="poisson"`` of :func:`collisional.invert`, but
with the largest member counted like the others: an old family's largest body erodes too).
Around the best grid point of the best run, ``refine`` candidates between its neighbours are
aged too and a parabola fitted to their misfits (least squares) gives D_pb; the interval is where
it rises by chi2_1(``confidence``) times the dispersion max(1, C_min / (bins - 2)). Comparing in
the run's bins matters: counted in other bins, the binned model and the observed alias and the
misfit jumps by tens between neighbouring candidates.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from breakups.settings import read_toml
from collisional.bins import sphere_diameter, sphere_mass
from collisional.family import SyntheticFamily
from fits.units import in_range, positive, to_si

YEAR_S = 365.25 * 86400.0


def family_bins(family: SyntheticFamily, grid, density: float) -> tuple[np.ndarray, np.ndarray]:
    """Bodies and mass [kg] per grid bin of the expected SFD of ``family``.

    The largest remnant is one body in its bin; the fragments are the expected N(>=D) - 1 taken
    at the bin edges and rounded (so the binned N(>=D) is within 0.5 of the expected one), down to where their mass (bins at their nominal mass)
    reaches the mass of the parent body less the largest remnant (the last bin is cut to close
    the budget).
    """
    edges = grid.edges
    centres = grid.centers
    lr = family.largest_remnant
    if not edges[0] <= lr < edges[-1]:
        raise ValueError(f"the largest remnant ({lr / 1e3:g} km) is outside the run's grid "
                         f"({edges[0] / 1e3:g}-{edges[-1] / 1e3:g} km)")
    cum = np.maximum(family.curve.number(np.minimum(edges, lr)) - 1.0, 0.0)
    cum[edges > lr] = 0.0
    cum = np.round(cum)
    counts = np.maximum(cum[:-1] - cum[1:], 0.0)
    k_lr = int(np.searchsorted(edges, lr, side="right") - 1)
    counts[k_lr] += 1.0
    m_body = sphere_mass(centres, density)
    budget = float(sphere_mass(family.d_pb, density))
    mass = counts * m_body
    above = np.cumsum(mass[::-1])[::-1]              # mass in bins >= k
    over = np.flatnonzero(above > budget)
    if over.size:
        k = int(over[-1])                            # the smallest-size bin that still fits partly
        room = budget - (above[k] - mass[k])
        counts[k] = math.floor(max(room, 0.0) / m_body[k])
        counts[:k] = 0.0
        mass = counts * m_body
    return counts, mass


def _background(background, base_dir):
    """(config dict, its folder) of a background given as a TOML path or a dict."""
    if isinstance(background, (str, Path)):
        path = Path(background)
        if not path.is_file():
            raise FileNotFoundError(f"background config {str(path)!r} does not exist")
        return read_toml(path, "a TOML background configuration")[0], path.resolve().parent
    if isinstance(background, dict):
        return copy.deepcopy(background), Path(base_dir) if base_dir is not None else Path.cwd()
    raise ValueError(f"background must be a TOML path or a dict, got {type(background).__name__}")


@dataclass(frozen=True)
class AgedFamily:
    """A synthetic family before and after ``age`` [s] in the background: the collisional
    :class:`collisional.io.Run` (population ``"family"``) and the family it started from."""

    family: SyntheticFamily
    age: float
    run: object
    seeds: tuple
    background: str = ""

    def number(self, diameters, aged: bool = True) -> np.ndarray:
        """Mean N(>=D) over the seeds at ``diameters`` [m], after (``aged``) or before the ageing."""
        d = np.atleast_1d(np.asarray(positive(diameters, "m", "diameters"), dtype=np.float64))
        t = self.age if aged else 0.0
        return np.mean([self.run.cumulative_at("family", t, d, seed=s) for s in self.seeds], axis=0)

    def members(self, d_min, seed=None) -> np.ndarray:
        """Diameters [m] of the aged family's bodies in one seed's run (default the first), largest
        first, from the bins reaching above ``d_min`` [m]: each bin's bodies at the diameter of its
        mean body mass (an aged family to invert as if observed)."""
        d_min = float(positive(d_min, "m", "d_min"))
        n, m, p = self.counts(seed)
        k = np.flatnonzero((n >= 1) & (self.run.edges[1:] > d_min))
        d = np.repeat(sphere_diameter(m[k] / n[k], self.run.densities[p]), np.round(n[k]).astype(np.int64))
        return np.sort(d)[::-1]

    def counts(self, seed=None) -> tuple[np.ndarray, np.ndarray, int]:
        """(bodies, mass [kg]) per bin of the aged family in one seed's run, and its population index."""
        s = self.seeds[0] if seed is None else seed
        i = self.run.time_index(self.age)
        p = self.run.populations.index("family")
        return self.run.number[s][i, p], self.run.mass[s][i, p], p

    def change(self, diameters) -> np.ndarray:
        """N_aged(>=D) / N_initial(>=D) - 1 at ``diameters`` [m]."""
        before = self.number(diameters, aged=False)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(before > 0, self.number(diameters) / before - 1.0, np.nan)


def age_family(family: SyntheticFamily, age, background, *, seeds=(1,), base_dir=None) -> AgedFamily:
    """Evolve ``family`` for ``age`` [s or Quantity] in ``background`` (module docstring)."""
    import collisional
    from collisional.config import load_config

    age = float(positive(to_si(age, "s", "age"), "s", "age"))
    cfg, base = _background(background, base_dir)
    pops = cfg.get("population") or []
    if not pops:
        raise ValueError("background config has no [[population]]")
    if any(p.get("name") == "family" for p in pops):
        raise ValueError("background config already has a population named 'family'")
    cfg.setdefault("run", {}).update(t_end=age / YEAR_S, output_times=[age / YEAR_S], seeds=list(seeds),
                                     output="")
    cfg["run"].pop("output_every", None)
    cfg.pop("plot", None)
    spec = load_config(cfg, base_dir=base).spec
    first = spec.populations[0]
    counts, mass = family_bins(family, spec.grid, first.density)
    fam = {"name": "family", "qstar": pops[0]["qstar"],
           "initial": {"number": counts.tolist(), "diameters_km": (spec.grid.centers / 1e3).tolist(),
                       "mass_kg": mass.tolist()}}
    for key in ("density", "decay"):
        if key in pops[0]:
            fam[key] = pops[0][key]
    cfg["population"] = pops + [fam]
    run = collisional.evolve(cfg, output=False, base_dir=base)
    return AgedFamily(family, age, run, tuple(seeds), str(background) if not isinstance(background, dict) else "dict")


@dataclass(frozen=True)
class AgedInversion:
    """Outcome of :func:`invert_aged`: best D_pb [m], its interval, the misfit of every run on
    the D_pb grid, and the inputs."""

    d_pb: float
    interval: tuple
    best_run: str
    d_pb_grid: np.ndarray
    misfit: dict                    # run name -> misfit on the grid
    inputs: dict = field(default_factory=dict)
    fine_d_pb: np.ndarray = field(default_factory=lambda: np.empty(0))   # the best run's refined grid
    fine_misfit: np.ndarray = field(default_factory=lambda: np.empty(0))

    def to_dict(self) -> dict:
        return {"d_pb_m": self.d_pb, "interval_m": list(self.interval), "best_run": self.best_run,
                "d_pb_grid_m": self.d_pb_grid.tolist(), "misfit": {k: v.tolist() for k, v in self.misfit.items()},
                "fine_d_pb_m": self.fine_d_pb.tolist(), "fine_misfit": self.fine_misfit.tolist(),
                "inputs": self.inputs}


def invert_aged(observed, library, completeness, age, background, *, d_pb, runs=None, seeds=(1,),
                confidence: float = 0.68, refine: int = 7,
                base_dir=None) -> AgedInversion:
    """Parent-body diameter of an old family with the ageing in the loop (module docstring).

    ``observed``: as for :func:`collisional.invert`; ``library``: an
    :class:`~collisional.family_data.SFDLibrary` (``runs`` selects from it); ``d_pb``: the grid of
    candidate D_pb [m] (at least 3, increasing); ``age`` [s or Quantity]; ``background``: a config
    for :func:`age_family`; ``seeds``: the ageing runs averaged per candidate.
    """
    from scipy import stats

    from collisional.family import scaled_family
    from collisional.family_data import as_observed_sfd
    from collisional.inverse import _version

    sfd = as_observed_sfd(observed)
    c = float(positive(completeness, "m", "completeness"))
    if sfd.above(c).number[-1] < 3:
        raise ValueError(f"only {sfd.above(c).number[-1]:g} observed member(s) with D >= completeness = {c / 1e3:g} km")
    grid = np.asarray(positive(d_pb, "m", "d_pb"), dtype=np.float64)
    if grid.ndim != 1 or grid.size < 3 or np.any(np.diff(grid) <= 0):
        raise ValueError("d_pb must be at least 3 increasing candidate diameters [m]")
    confidence = float(in_range(confidence, "", "confidence", 0.01, 0.999))
    refine = int(in_range(refine, "", "refine", 3, 50))
    from collisional.config import load_config

    cfg, base = _background(background, base_dir)
    cfg.setdefault("run", {})["t_end"] = float(to_si(age, "s", "age")) / YEAR_S
    all_edges = load_config(cfg, base_dir=base).spec.grid.edges
    first = int(np.searchsorted(all_edges, c))            # the first run bin entirely above completeness
    edges = all_edges[first:][all_edges[first:] <= sfd.diameter[0]]   # the last bin is open above
    if edges.size < 2:
        raise ValueError(f"the run's size grid has fewer than 2 bin edges between the completeness "
                         f"{c / 1e3:g} km and the largest member ({sfd.diameter[0] / 1e3:g} km)")
    n_obs = _bin_counts(_observed_cumulative(sfd, edges))
    lib = library.select(runs) if runs is not None else library

    def deviance(run, d):
        aged = age_family(scaled_family(run, d / run.d_target), age, background, seeds=seeds, base_dir=base_dir)
        lam = np.mean([_open_top(aged.counts(s)[0][first:], n_obs.size) for s in seeds], axis=0)
        lam = np.maximum(lam, 1e-3)   # a bin no seed fills: 1e-3 expected bodies
        nlog = np.where(n_obs > 0, n_obs * np.log(np.where(n_obs > 0, n_obs, 1.0) / lam), 0.0)
        return float(2.0 * np.sum(lam - n_obs + nlog))

    misfit = {run.name: np.array([deviance(run, d) for d in grid]) for run in lib}
    best_run = min(misfit, key=lambda name: misfit[name].min())
    i = int(np.argmin(misfit[best_run]))
    lo_i, hi_i = max(i - 1, 0), min(i + 1, grid.size - 1)
    fine = np.geomspace(grid[lo_i], grid[hi_i], refine)
    fine_misfit = np.array([deviance(lib[best_run], d) for d in fine])
    x = np.log10(fine)
    coef = np.polyfit(x, fine_misfit, 2)
    j = int(np.argmin(fine_misfit))
    if coef[0] > 0 and x[0] <= -coef[1] / (2 * coef[0]) <= x[-1]:
        log_best = -coef[1] / (2 * coef[0])
        m_best = float(np.polyval(coef, log_best))
    else:   # no minimum inside the refined window: the best refined point
        log_best, m_best, coef = float(x[j]), float(fine_misfit[j]), None
    dispersion = max(1.0, m_best / max(1, n_obs.size - 2))
    level = m_best + dispersion * stats.chi2.ppf(confidence, 1)
    lo, hi = _crossings(np.log10(grid), misfit[best_run], log_best, level, coef)
    inputs = {"observed": getattr(sfd, "source", "") or "diameters", "completeness_m": c,
              "age_s": float(to_si(age, "s", "age")), "runs": lib.names, "seeds": list(seeds),
              "background": str(background) if not isinstance(background, dict) else "dict",
              "refine": refine, "confidence": confidence, "dispersion": dispersion, "version": _version()}
    return AgedInversion(10.0 ** log_best, (10.0 ** lo, 10.0 ** hi), best_run, grid, misfit, inputs,
                         fine, fine_misfit)


def _open_top(counts: np.ndarray, n_bins: int) -> np.ndarray:
    """The first ``n_bins`` - 1 of ``counts`` and, as the last, the sum of the rest (open bin)."""
    return np.append(counts[:n_bins - 1], counts[n_bins - 1:].sum())


def _observed_cumulative(sfd, edges) -> np.ndarray:
    """Observed N(>=edge) of a member table (a step function)."""
    idx = np.searchsorted(-sfd.diameter, -edges, side="right")
    return np.where(idx > 0, sfd.number[np.maximum(idx - 1, 0)], 0.0)


def _bin_counts(cum: np.ndarray) -> np.ndarray:
    """Counts between consecutive edges from N(>=edge); the last bin is open above."""
    return np.maximum(np.append(cum[:-1] - cum[1:], cum[-1]), 0.0)


def _crossings(x, y, x_best, level, coef):
    """Where the misfit reaches ``level`` on either side of ``x_best``: from the local parabola
    when it has one, else by linear interpolation on the grid (the grid's end if never)."""
    if coef is not None:
        a, b, c0 = coef
        disc = b * b - 4 * a * (c0 - level)
        if disc > 0:
            r = np.sort((-b + np.array([-1.0, 1.0]) * math.sqrt(disc)) / (2 * a))
            return float(max(r[0], x[0])), float(min(r[1], x[-1]))
    ends = []
    for side in (-1, 1):
        idx = np.flatnonzero((x < x_best) if side < 0 else (x > x_best))
        idx = idx[::-1] if side < 0 else idx
        edge = x[0] if side < 0 else x[-1]
        prev_x, prev_y = x_best, float(np.interp(x_best, x, y))
        for j in idx:
            if y[j] >= level:
                edge = prev_x + (level - prev_y) * (x[j] - prev_x) / (y[j] - prev_y) if y[j] != prev_y else x[j]
                break
            prev_x, prev_y = x[j], y[j]
        ends.append(float(edge))
    return ends[0], ends[1]
