"""Parent-body size of an asteroid family from its observed SFD (the inverse problem).

The observed cumulative SFD above a completeness diameter is compared with a library of
breakup models, each stretched to a trial parent-body diameter D_pb:

* a library of simulated SFDs (Durda et al. 2007 runs, the project's own catalogs): the run's
  SFD scaled linearly by f, D_pb = f x D_target (Sevecek et al. 2017, Sect. 1 and 5);
* a parametric relation of :mod:`fits.relations` on a grid of (Q_eff/Q*_D or Q/Q*_D, v_imp,
  phi): largest remnant + largest fragment + power-law tail (:func:`collisional.family.relation_family`),
  which at fixed energy ratio is self-similar in the diameter of the total mass.

Two misfits:

``"scaling"``
    The method of Durda et al. (2007) and Sevecek et al. (2017): the sum of squared differences
    of log10 N(>=D) between the observed and the scaled model SFD, evaluated at the observed
    diameters above completeness (or on a log grid), over sigma^2 (sigma = 0.1 dex by default).
    Both curves continue above their largest body with slope :data:`family.TOP_SLOPE`, and model
    bodies larger than the observed largest one enter as extra points, so a model with too
    large or too small a largest remnant is penalised either way.
``"poisson"``
    The counts as counts: the Poisson deviance (Cash statistic)
    C = 2 sum_b [lambda_b - n_b + n_b ln(n_b / lambda_b)] of the observed numbers n_b of
    fragments (every member but the largest) in log-D bins above completeness against the
    model's expected numbers lambda_b (the last bin open-ended above the largest member), plus
    the largest remnant, one body, by its size: ((log D_lr,obs - log D_lr,model) / lr_sigma)^2.
    Delta C is -2 Delta ln L, so the profile likelihood of D_pb (minimised over runs) gives a
    confidence interval.

For every run, D_pb is found on a log grid and refined continuously with
:func:`scipy.optimize.minimize_scalar`; runs are ranked by misfit. The uncertainty of D_pb
comes from the profile likelihood (Poisson) and/or a Poisson bootstrap over the observed
members (the largest remnant is kept: it is one body, not a sample), refitting every
replicate over the whole library.
"""
from __future__ import annotations

import json
import math
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import optimize, stats

from collisional.family import TOP_SLOPE, ModelCurve, SyntheticFamily, _NoFamily, relation_family
from collisional.family import _collapse as _collapse_rows
from collisional.family_data import SFDLibrary, as_observed_sfd, load_sfd_library
from fits.sfd import CumulativeSFD
from fits.units import in_range, positive

METHODS = ("scaling", "poisson")
_OFFSET = 100.0   # decades between concatenated tables in the vectorised interpolation
_LAMBDA_FLOOR = 1e-12
_CHUNK = 4_000_000  # evaluated points per chunk (memory bound)
#: At most this many members above completeness: the interval is widened to the profile one
#: (docs/inversion.md, "Few members and a largest member beyond the library").
FEW_MEMBERS = 5


# ---------------------------------------------------------------------------------------------
# library members: a template curve and how it stretches with D_pb


@dataclass(frozen=True)
class _Member:
    """One library entry: its SFD ``template`` at unit scale and the scale at a given D_pb."""

    name: str
    template: ModelCurve
    params: dict
    kind: str                      # "scaled" or "relation"
    d_target: float = math.nan     # scaled: simulated target diameter [m]

    def log_scale(self, d_pb: np.ndarray) -> np.ndarray:
        """log10 of the factor that stretches the template to parent-body diameter ``d_pb``."""
        d_pb = np.asarray(d_pb, dtype=np.float64)
        if self.kind == "scaled":
            return np.log10(d_pb / self.d_target)
        return np.log10(self.params["_d_tot"](d_pb))

    def fit_parameters(self, d_pb: float) -> dict:
        """The run's parameters at parent-body diameter ``d_pb`` [m] (SI, JSON-friendly)."""
        p = {k: v for k, v in self.params.items() if not k.startswith("_")}
        if self.kind == "scaled":
            f = d_pb / self.d_target
            p.update(f=f, d_proj=p.get("d_proj", math.nan) * f)
        else:
            p.update(f=math.nan, d_proj=float(self.params["_d_proj"](np.array([d_pb]))[0]))
        return p

    def family(self, d_pb: float) -> SyntheticFamily:
        """The model family of this entry at parent-body diameter ``d_pb`` [m]."""
        s = float(self.log_scale(np.array([d_pb]))[0])
        t = self.template
        curve = ModelCurve(t.log_d + s, t.log_n, t.low_slope, t.resolved_min * 10.0 ** s)
        d = 10.0 ** curve.log_d[::-1]
        return SyntheticFamily(CumulativeSFD(d, 10.0 ** curve.log_n[::-1], self.name), d_pb, self.name,
                               self.fit_parameters(d_pb), curve)


def _members_from_sfd_library(lib: SFDLibrary) -> list[_Member]:
    out = []
    for run in lib:
        curve = ModelCurve.from_sfd(run.sfd, resolved_min=run.resolved_diameter)
        out.append(_Member(run.name, curve, {**run.parameters(), "source": run.source}, "scaled", run.d_target))
    return out


@dataclass(frozen=True)
class RelationLibrary:
    """A grid of breakups from a parametric relation, used as an inversion library.

    Entries are all combinations of the energy ratio ``x`` (Q_eff/Q*_D for ``sevecek2017``,
    Q/Q*_D for ``morbidelli2009``), impact speed ``v_imp`` [m/s] and angle ``phi`` [deg]. The
    fragment tail continues the largest fragment (``d_min_ratio=None``) or reaches down to
    ``d_min_ratio`` times the diameter of the total mass.
    """

    relation: str = "sevecek2017"
    x: tuple = tuple(np.round(np.geomspace(0.02, 20.0, 16), 4))
    v_imp: tuple = (3e3, 4e3, 5e3, 6e3, 7e3)
    phi: tuple = (45.0,)
    law: str = "benz_asphaug_1999"
    rho_pb: float = 2700.0
    rho_proj: float | None = None
    d_min_ratio: float | None = None

    def members(self) -> list[_Member]:
        """One library entry per grid point; points where the relation leaves no body of at least
        1e-3 D_pb (e.g. morbidelli2009 far above x = 10) are left out."""
        import fits.relations

        rel = fits.relations.get(self.relation)  # ValueError naming the available relations
        rho_p = self.rho_pb if self.rho_proj is None else self.rho_proj
        d_ref = 10e3
        out = []
        for v in self.v_imp:
            for phi in self.phi:
                for x in self.x:
                    try:
                        fam = relation_family(rel, d_ref, v, phi=phi, x=x, law=self.law, rho_pb=self.rho_pb,
                                              rho_proj=self.rho_proj)
                    except _NoFamily:
                        continue
                    p = fam.parameters
                    d_proj_of = _ProjectileSize(v, x, phi, p["energy"] == "Q_eff", self.law, self.rho_pb, rho_p)

                    def d_tot_of(d_pb, d_proj_of=d_proj_of):
                        d_pb = np.asarray(d_pb, float)
                        return np.cbrt(d_pb ** 3 + rho_p / self.rho_pb * d_proj_of(d_pb) ** 3)

                    if self.d_min_ratio is not None:  # tail down to d_min_ratio x D_tot
                        d_tot_ref = float(d_tot_of(np.array([d_ref]))[0])
                        fam = relation_family(rel, d_ref, v, phi=phi, x=x, law=self.law, rho_pb=self.rho_pb,
                                              rho_proj=self.rho_proj, d_min=self.d_min_ratio * d_tot_ref)
                    s_ref = math.log10(float(d_tot_of(np.array([d_ref]))[0]))
                    c = fam.curve
                    template = ModelCurve(c.log_d - s_ref, c.log_n, c.low_slope, c.resolved_min / 10.0 ** s_ref)
                    name = f"{self.relation}_x{x:g}_v{v / 1e3:g}_phi{phi:g}"
                    params = {"v_imp": float(v), "phi": float(phi), "x": float(x), "energy": p["energy"],
                              "q": p["q"], "M_lr/M_tot": p["M_lr/M_tot"], "M_lf/M_tot": p["M_lf/M_tot"],
                              "relation": self.relation, "law": self.law,
                              "_d_proj": d_proj_of, "_d_tot": d_tot_of}
                    out.append(_Member(name, template, params, "relation"))
        if not out:
            raise ValueError(f"relation {self.relation!r} gives no usable family anywhere on the grid "
                             f"x = {self.x}, v_imp = {self.v_imp} m/s")
        return out


class _ProjectileSize:
    """d_proj(D_pb) for fixed (x, v_imp, phi): :func:`fits.projectile_diameter` on a log grid of
    D_pb (5 per decade, built for the range asked), interpolated in log d/D_pb vs log D_pb."""

    def __init__(self, v, x, phi, effective, law, rho_pb, rho_proj):
        self.args = dict(phi=phi, effective=effective, law=law, rho_pb=rho_pb, rho_proj=rho_proj)
        self.v, self.x = v, x
        self.log_d = np.empty(0)
        self.log_ratio = np.empty(0)

    def __call__(self, d_pb):
        import fits

        log_d = np.log10(np.asarray(d_pb, dtype=np.float64))
        lo, hi = float(log_d.min()), float(log_d.max())
        if self.log_d.size == 0 or lo < self.log_d[0] or hi > self.log_d[-1]:
            a = math.floor(10 * min(lo, self.log_d[0] if self.log_d.size else lo)) / 10 - 0.2
            b = math.ceil(10 * max(hi, self.log_d[-1] if self.log_d.size else hi)) / 10 + 0.2
            grid = np.round(np.arange(a, b + 1e-9, 0.2), 10)
            d = 10.0 ** grid
            dp = np.asarray(fits.projectile_diameter(d, self.v, self.x, **self.args), dtype=np.float64)
            self.log_d, self.log_ratio = grid, np.log10(dp / d)
        return np.asarray(d_pb, dtype=np.float64) * 10.0 ** np.interp(log_d, self.log_d, self.log_ratio)


def resolve_library(library, runs=None) -> tuple[list[_Member], str]:
    """Library entries and a description from a folder path, a relation name or a library object."""
    if isinstance(library, SFDLibrary):
        lib, desc = library, library.name or "SFD library"
    elif isinstance(library, RelationLibrary):
        members = library.members()
        return _select(members, runs, library.relation), f"relation {library.relation}"
    elif isinstance(library, (str, Path)):
        path = Path(library)
        if path.is_dir():
            lib, desc = load_sfd_library(path), str(path)
        else:
            try:
                import fits.relations
                available = list(fits.relations.available())
            except (ImportError, AttributeError):
                available = []
            if str(library) in available:
                rl = RelationLibrary(str(library))
                return _select(rl.members(), runs, str(library)), f"relation {library}"
            raise ValueError(f"library {str(library)!r} is neither a folder of simulated SFDs nor a relation "
                             f"name (relations: {', '.join(available) if available else 'fits.relations not available'})")
    else:
        raise ValueError(f"library must be a folder path, a relation name, an SFDLibrary or a RelationLibrary, "
                         f"got {type(library).__name__}")
    if runs is not None:
        lib = lib.select(runs)
    return _members_from_sfd_library(lib), desc


def _select(members, runs, desc):
    if runs is None:
        return members
    names = [runs] if isinstance(runs, str) else list(runs)
    known = {m.name for m in members}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown run(s) {', '.join(map(repr, unknown))} in {desc} "
                         f"(e.g. {', '.join(m.name for m in members[:3])})")
    return [m for m in members if m.name in set(names)]


# ---------------------------------------------------------------------------------------------
# the observed family


@dataclass(frozen=True)
class _Observed:
    sfd: CumulativeSFD          # rows above completeness, D decreasing
    full: CumulativeSFD         # every observed row
    completeness: float
    multiplicity: np.ndarray    # members per row (integers, first row holds the largest remnant)
    all_mass_diameter: float    # (sum D^3)^(1/3) of every observed member [m]

    @property
    def largest(self) -> float:
        return float(self.sfd.diameter[0])


def _prepare_observed(observed, completeness) -> _Observed:
    sfd = as_observed_sfd(observed)
    d, n = _collapse_rows(sfd.diameter, sfd.number)  # tied diameters: N(>=D) is the largest count
    sfd = CumulativeSFD(d, n, sfd.source)
    c = float(positive(completeness, "m", "completeness"))
    if c > sfd.diameter[0]:
        raise ValueError(f"completeness = {c / 1e3:g} km is above the largest observed member "
                         f"({sfd.diameter[0] / 1e3:g} km): nothing left to fit")
    above = sfd.above(c)
    if above.number[-1] < 3:
        raise ValueError(f"only {above.number[-1]:g} observed member(s) with D >= completeness = {c / 1e3:g} km; "
                         "the fit needs at least 3 (lower the completeness limit)")
    rounded = np.round(above.number)
    mult = np.diff(rounded, prepend=0.0)
    mult[0] = max(mult[0], 1.0)
    mult = np.maximum(mult, 0.0)
    counts = np.diff(np.round(sfd.number), prepend=0.0).clip(min=0)
    counts[0] = max(counts[0], 1.0)
    mass_d = float(np.cbrt(np.sum(counts * sfd.diameter ** 3)))
    return _Observed(above, sfd, c, mult, mass_d)


# ---------------------------------------------------------------------------------------------
# vectorised evaluation of many stretched templates


class _Tables:
    """The templates of all members, padded to one width, for batched interpolation."""

    def __init__(self, members: list[_Member]):
        padded = [m.template.padded() for m in members]
        width = max(x.size for x, _ in padded)
        n = len(members)
        self.x = np.empty((n, width))
        self.y = np.empty((n, width))
        self.rows_x = np.full((n, width - 2), np.nan)   # unpadded rows (for bodies above the observed)
        self.rows_y = np.full((n, width - 2), np.nan)
        for i, (x, y) in enumerate(padded):
            k = x.size
            self.x[i, :k], self.y[i, :k] = x, y
            # repeat the far end with tiny increments: strictly increasing x, constant y
            self.x[i, k:] = x[-1] + 1e-6 * np.arange(1, width - k + 1)
            self.y[i, k:] = y[-1]
            self.rows_x[i, :k - 2], self.rows_y[i, :k - 2] = x[1:-1], y[1:-1]
        self.resolved_min = np.array([math.log10(m.template.resolved_min) for m in members])
        self.lr_log_d = np.array([m.template.log_d[-1] for m in members])  # the largest body
        self.lr_n = np.array([10.0 ** m.template.log_n[-1] for m in members])

    def log_n(self, idx: np.ndarray, shift: np.ndarray, query: np.ndarray) -> np.ndarray:
        """log10 N(>=D) of members ``idx`` stretched by ``shift`` (n, G) at log10 D ``query`` (P,)."""
        n, g = shift.shape
        p = query.size
        out = np.empty((n, g, p))
        per = max(1, _CHUNK // max(1, g * p))
        for lo in range(0, n, per):
            hi = min(n, lo + per)
            k = np.arange((hi - lo) * g, dtype=np.float64).reshape(hi - lo, g, 1) * _OFFSET
            xp = (self.x[idx[lo:hi], None, :] + shift[lo:hi, :, None] + k).ravel()
            fp = np.broadcast_to(self.y[idx[lo:hi], None, :], (hi - lo, g, self.x.shape[1])).ravel()
            out[lo:hi] = np.interp((query[None, None, :] + k).ravel(), xp, fp).reshape(hi - lo, g, p)
        return out


class _Misfit:
    """Scaling misfit or Poisson deviance of stretched templates against one observed family."""

    def __init__(self, method, obs: _Observed, tables: _Tables, *, sigma, points, bins_per_decade, lr_sigma=0.02):
        self.method, self.obs, self.tables, self.sigma, self.lr_sigma = method, obs, tables, sigma, lr_sigma
        self.evaluations = 0  # (run, D_pb) misfit evaluations, for the benchmark
        d, n = obs.sfd.diameter, obs.sfd.number
        self.log_d_lr = math.log10(obs.largest)
        self.observed_points = points == "observed"
        # a table of integer counts lists members (N(>=D) is a step function); non-integer N is a
        # sampled curve (e.g. digitised), read between its rows by log-log interpolation
        full_n = obs.full.number
        self.smooth = not np.allclose(full_n, np.round(full_n), rtol=0.0, atol=1e-9)
        if self.smooth:
            dd, nn = _collapse_rows(obs.full.diameter, full_n)
            self._curve = (np.log10(dd[::-1]), np.log10(nn[::-1]))
        if method == "scaling":
            if self.observed_points:
                self.query = np.log10(d)
                self.row_of_point = np.arange(d.size)
            else:
                per_decade = int(points)
                span = math.log10(obs.largest / obs.completeness)
                k = max(2, int(math.ceil(span * per_decade)) + 1)
                self.query = np.linspace(math.log10(obs.completeness), self.log_d_lr, k)
                # index of the observed row giving N(>=D) at each grid point (step function)
                self.row_of_point = np.searchsorted(-d, -(10.0 ** self.query), side="right") - 1
                self.row_of_point = np.clip(self.row_of_point, 0, d.size - 1)
            if self.smooth and not self.observed_points:
                self.y_obs = np.interp(self.query, *self._curve)
            else:
                self.y_obs = np.log10(n[self.row_of_point])
        else:
            span = math.log10(obs.largest / obs.completeness)
            k = int(math.floor(span * bins_per_decade)) + 1
            edges = obs.completeness * 10.0 ** (np.arange(k + 1) / bins_per_decade)
            self.query = np.log10(edges)  # the last edge lies above the largest member
            if self.smooth:
                x, y = self._curve
                cum = np.where(self.query <= x[-1], 10.0 ** np.interp(self.query, x, y), 0.0)
                self.n_obs = self._fragment_bins(cum, 10.0 ** y[-1])
            else:
                self.n_obs = self._bin_counts(n)

    # -- observed side -------------------------------------------------------------------------
    def _cumulative_at_edges(self, number_rows: np.ndarray) -> np.ndarray:
        d = self.obs.sfd.diameter
        idx = np.searchsorted(-d, -(10.0 ** self.query), side="right")  # rows with D >= edge
        return np.where(idx > 0, number_rows[np.maximum(idx - 1, 0)], 0.0)

    @staticmethod
    def _fragment_bins(cum: np.ndarray, n_lr: float) -> np.ndarray:
        """Counts per bin of the fragments (all but the largest remnant) from N(>=edge)."""
        frag = np.maximum(cum - n_lr, 0.0)
        return np.append(frag[:-1] - frag[1:], frag[-1])  # last bin: open above the last edge

    def _bin_counts(self, number_rows: np.ndarray) -> np.ndarray:
        return self._fragment_bins(self._cumulative_at_edges(number_rows), number_rows[0])

    def replicate(self, row_counts: np.ndarray):
        """Observed arrays of a bootstrap replicate with ``row_counts`` members per row."""
        cum = np.cumsum(row_counts)
        if self.method == "scaling":
            present = row_counts[self.row_of_point] > 0 if self.observed_points else np.ones(self.query.size, bool)
            return np.log10(np.maximum(cum[self.row_of_point], 1.0)), present.astype(np.float64)
        return self._bin_counts(cum), None

    # -- model side ----------------------------------------------------------------------------
    def model(self, idx, shift):
        """Model values at the query points: log10 N (scaling) or expected counts per bin (poisson)."""
        log_n = self.tables.log_n(idx, shift, self.query)
        self.evaluations += shift.size
        if self.method == "scaling":
            return log_n
        frag = np.maximum(10.0 ** log_n - self.tables.lr_n[idx][:, None, None], 0.0)
        lam = np.concatenate((frag[..., :-1] - frag[..., 1:], frag[..., -1:]), axis=-1)
        return np.maximum(lam, _LAMBDA_FLOOR)

    def lr_term(self, idx, shift) -> np.ndarray:
        """Poisson only: -2 ln of the lognormal likelihood (sigma ``lr_sigma`` dex) of the observed
        largest remnant's size given the model's, shape (n, G)."""
        r = (self.log_d_lr - (self.tables.lr_log_d[idx][:, None] + shift)) / self.lr_sigma
        return r * r

    def top_term(self, idx, shift) -> np.ndarray:
        """Scaling only: model bodies larger than the observed largest member, against the observed
        curve continued with slope TOP_SLOPE (sum of squared residuals / sigma^2), shape (n, G)."""
        x = self.tables.rows_x[idx][:, None, :] + shift[:, :, None]
        y = self.tables.rows_y[idx][:, None, :]
        above = np.isfinite(x) & (x > self.log_d_lr + 1e-9)  # (the largest body itself is a point already)
        r = np.where(above, y - TOP_SLOPE * (np.where(above, x, 0.0) - self.log_d_lr), 0.0)
        return np.sum(r * r, axis=-1) / self.sigma ** 2

    def misfit(self, model, top=None, y_obs=None, weight=None, n_obs=None) -> np.ndarray:
        """Misfit of model values (n, G, P) against the observed (or replicate) arrays."""
        if self.method == "scaling":
            y = self.y_obs if y_obs is None else y_obs
            r = model - y
            if weight is not None:
                r = r * np.sqrt(weight)
            return np.sum(r * r, axis=-1) / self.sigma ** 2 + (0.0 if top is None else top)
        n = self.n_obs if n_obs is None else n_obs
        nlog = np.where(n > 0, n * np.log(np.where(n > 0, n, 1.0)), 0.0)
        return 2.0 * np.sum(model - n + nlog - n * np.log(model), axis=-1) + (0.0 if top is None else top)

    def below_resolution(self, idx, shift) -> np.ndarray:
        """Fraction of the query points below each stretched template's smallest tabulated body."""
        lim = self.tables.resolved_min[idx][:, None] + shift
        q = self.query if self.method == "scaling" else self.query[:-1]
        return np.mean(q[None, None, :] < lim[..., None], axis=-1)

    def extra_term(self, idx, shift) -> np.ndarray:
        """The misfit part that does not depend on the (bootstrapped) fragments, shape (n, G)."""
        return self.top_term(idx, shift) if self.method == "scaling" else self.lr_term(idx, shift)

    def evaluate(self, idx, shift, **replicate) -> np.ndarray:
        return self.misfit(self.model(idx, shift), self.extra_term(idx, shift), **replicate)


# ---------------------------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class RunFit:
    """The best fit of one library run: D_pb [m], scale factor f, misfit and run parameters."""

    rank: int
    name: str
    d_pb: float
    f: float
    misfit: float
    delta: float
    below_resolution: float
    at_bound: bool
    parameters: dict

    def to_dict(self) -> dict:
        return {"rank": self.rank, "name": self.name, "d_pb_m": self.d_pb, "f": self.f, "misfit": self.misfit,
                "delta_misfit": self.delta, "fraction_below_resolution": self.below_resolution,
                "at_bound": self.at_bound, "parameters": _jsonable(self.parameters)}


@dataclass(frozen=True)
class InversionResult:
    """Outcome of :func:`invert`.

    ``d_pb`` [m] is the best parent-body diameter and ``interval`` its ``confidence`` interval
    (from ``interval_method``: ``"profile"`` likelihood or ``"bootstrap"`` percentiles);
    ``ranked`` lists every run's best fit, best first. ``interval_method`` gains "+profile" and/or
    "+largest-member" where that interval was widened, and ``warnings``: why the interval was
    widened beyond the bootstrap or profile one (few members above completeness; a largest member
    no library run can make), one sentence each; :meth:`summary` and ``breakups invert`` print them.
    """

    d_pb: float
    interval: tuple
    confidence: float
    interval_method: str
    method: str
    ranked: tuple
    observed: CumulativeSFD
    completeness: float
    library: str
    profile_d_pb: np.ndarray
    profile_misfit: np.ndarray
    profile_interval: tuple | None
    bootstrap_d_pb: np.ndarray
    bootstrap_interval: tuple | None
    bootstrap_best_runs: dict
    d_pb_range: tuple
    dispersion: float = 1.0
    observed_all: CumulativeSFD | None = None
    mass_diameter: float = math.nan
    stats: dict = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)
    _members: tuple = field(default=(), repr=False)
    warnings: tuple = ()

    @property
    def best(self) -> RunFit:
        return self.ranked[0]

    def model(self, rank: int = 0) -> SyntheticFamily:
        """The model family of the run ranked ``rank`` (0 = best) at its best D_pb."""
        fit = self.ranked[rank]
        member = next(m for m in self._members if m.name == fit.name)
        return member.family(fit.d_pb)

    def summary(self, top: int = 10) -> str:
        lo, hi = self.interval
        lines = [
            f"parent-body inversion ({self.method} misfit) of {self.inputs.get('observed', 'observed SFD')}",
            f"  library: {self.library} ({len(self.ranked)} runs); completeness {self.completeness / 1e3:g} km; "
            f"{int(round(self.observed.number[-1]))} members above it, largest {self.observed.diameter[0] / 1e3:g} km",
            f"  D_pb = {self.d_pb / 1e3:.4g} km, {100 * self.confidence:.0f} % interval "
            f"[{lo / 1e3:.4g}, {hi / 1e3:.4g}] km ({self.interval_method})",
        ]
        lines += [f"  warning: {w}" for w in self.warnings]
        if self.method == "poisson":
            lines.append(f"  Poisson deviance of the best run {self.best.misfit:.4g}; dispersion phi = {self.dispersion:.3g}"
                         + (" (profile threshold widened by phi)" if self.dispersion > 1 else ""))
        if self.d_pb < self.mass_diameter:
            lines.append(f"  note: D_pb is below the diameter of the observed mass, (sum D^3)^(1/3) = "
                         f"{self.mass_diameter / 1e3:.4g} km: the model's largest remnant is smaller than the observed one")
        near = self.ranked[:5]
        lines.append(f"  D_pb of the 5 best runs: {min(r.d_pb for r in near) / 1e3:.4g}-{max(r.d_pb for r in near) / 1e3:.4g} km")
        if self.profile_interval is not None and self.interval_method != "profile":
            lines.append(f"  profile-likelihood interval [{self.profile_interval[0] / 1e3:.4g}, "
                         f"{self.profile_interval[1] / 1e3:.4g}] km")
        if self.bootstrap_interval is not None and self.interval_method != "bootstrap":
            lines.append(f"  bootstrap interval ({self.bootstrap_d_pb.size} replicates) "
                         f"[{self.bootstrap_interval[0] / 1e3:.4g}, {self.bootstrap_interval[1] / 1e3:.4g}] km")
        if self.bootstrap_best_runs:
            common = sorted(self.bootstrap_best_runs.items(), key=lambda kv: -kv[1])[:3]
            n = max(1, self.bootstrap_d_pb.size)
            lines.append("  bootstrap best runs: " + ", ".join(f"{k} {100 * v / n:.0f} %" for k, v in common))
        lines.append(f"  {'rank':>4} {'run':<28} {'D_pb [km]':>10} {'f':>7} {'misfit':>10} {'delta':>9} "
                     f"{'v [km/s]':>8} {'phi':>5} {'d_proj [km]':>11} {'x/ratio':>8}")
        for fit in self.ranked[:top]:
            p = fit.parameters
            extra = p.get("x", p.get("log_mass_ratio", math.nan))
            flag = " (at D_pb bound)" if fit.at_bound else ""
            flag += f" ({100 * fit.below_resolution:.0f} % of points below the run's resolution)" \
                if fit.below_resolution > 0.2 else ""
            f_text = f"{fit.f:>7.4g}" if math.isfinite(fit.f) else f"{'-':>7}"
            lines.append(f"  {fit.rank:>4} {fit.name:<28} {fit.d_pb / 1e3:>10.4g} {f_text} {fit.misfit:>10.4g} "
                         f"{fit.delta:>9.3g} {p.get('v_imp', math.nan) / 1e3:>8.3g} {p.get('phi', math.nan):>5.0f} "
                         f"{p.get('d_proj', math.nan) / 1e3:>11.4g} {extra:>8.3g}{flag}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {
            "d_pb_m": self.d_pb, "interval_m": list(self.interval), "confidence": self.confidence,
            "interval_method": self.interval_method, "method": self.method,
            "profile_interval_m": None if self.profile_interval is None else list(self.profile_interval),
            "bootstrap_interval_m": None if self.bootstrap_interval is None else list(self.bootstrap_interval),
            "bootstrap_replicates": int(self.bootstrap_d_pb.size),
            "bootstrap_best_runs": dict(self.bootstrap_best_runs),
            "completeness_m": self.completeness, "library": self.library, "d_pb_range_m": list(self.d_pb_range),
            "dispersion": self.dispersion, "observed_mass_diameter_m": self.mass_diameter, "stats": self.stats,
            "warnings": list(self.warnings),
            "observed_members_above_completeness": float(self.observed.number[-1]),
            "ranked": [r.to_dict() for r in self.ranked], "inputs": _jsonable(self.inputs),
        }

    def write_json(self, path, extra: dict | None = None) -> Path:
        """The result (and the entries of ``extra``, e.g. the interloper report) as JSON, written atomically."""
        return _atomic_write_text(Path(path), json.dumps({**self.to_dict(), **_jsonable(extra or {})}, indent=1))

    def plot(self, path, top: int = 3) -> Path:
        """PNG of the observed cumulative SFD against the ``top`` best model SFDs."""
        return plot_inversion(self, Path(path), top=top)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items() if not str(k).startswith("_")}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    return obj


def _atomic_write_text(path: Path, text: str) -> Path:
    from breakups.atomic import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


# ---------------------------------------------------------------------------------------------
# the inversion


def invert(observed, library, completeness, *, method: str = "scaling", runs=None, d_pb_range=None,
           n_grid: int = 240, points="observed", sigma: float = 0.1, bins_per_decade: float = 10.0,
           lr_sigma: float = 0.02,
           n_bootstrap: int = 200, confidence: float = 0.68, seed=0, overdispersion: bool = True,
           interval: str = "auto", progress=None) -> InversionResult:
    """Parent-body diameter of a family from its observed SFD above ``completeness``.

    Parameters
    ----------
    observed : member diameters [m] (array or Quantity), a :class:`fits.sfd.CumulativeSFD`
        or the path of a file :func:`collisional.family_data.load_observed` reads.
    library : the path of a folder of simulated SFDs (Durda-style ``.sfd`` files), a relation
        name of :mod:`fits.relations` (``"sevecek2017"``, ``"morbidelli2009"``), an
        :class:`~collisional.family_data.SFDLibrary` or a :class:`RelationLibrary`.
    completeness : diameter [m] above which the observed SFD is complete.
    method : ``"scaling"`` (log N misfit, Durda et al. 2007) or ``"poisson"`` (counts likelihood).
    runs : optional names of the library runs to use.
    d_pb_range : (min, max) D_pb [m]; default 0.9 to 20 times the diameter of the observed mass,
        (sum D^3)^(1/3) over every observed member (0.9: digitised libraries have largest
        remnants up to a few per cent above their target).
    n_grid : log-spaced D_pb grid points before the continuous refinement per run.
    points : ``"observed"`` (the scaling misfit at the observed diameters) or a number of
        log-spaced points per decade.
    sigma : dex, the scale of the scaling misfit (misfit = sum of squared residuals / sigma^2).
    bins_per_decade : log-D bins of the Poisson likelihood.
    lr_sigma : dex, Poisson only: the scatter allowed between the observed and the model largest
        remnant's size (lognormal term; the largest remnant is one body, not a count).
    n_bootstrap : Poisson-bootstrap replicates over the observed members (0: none).
    confidence : probability content of the interval (e.g. 0.68 or 0.95).
    seed : seed of the bootstrap.
    overdispersion : Poisson only: widen the profile-likelihood threshold by the dispersion
        phi = max(1, C_min / (bins - 2)) (quasi-likelihood), so that a family the library
        cannot describe (C_min >> dof) does not get a falsely narrow interval.
    interval : which interval is the result's ``interval``: ``"bootstrap"``, ``"profile"``
        (Poisson only) or ``"auto"``: the bootstrap one when ``n_bootstrap`` > 0, else the profile.
        Measured coverage (benchmarks/bench_invert.py, 100 synthetic families): the bootstrap
        intervals are close to nominal when the true run is in the library, the Poisson profile
        ones too narrow (it ignores the choice among runs); both are too narrow when the library
        lacks the true breakup. Both are always computed when possible.
    progress : a :class:`breakups.progress.Progress`-like object (``update(position)``) or None.

    Returns
    -------
    :class:`InversionResult` with the best D_pb [m], its interval, and the ranked runs (each with
    D_pb, f, misfit and run parameters).
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    confidence = float(in_range(confidence, "", "confidence", 0.01, 0.999))
    if not (points == "observed" or (isinstance(points, (int, np.integer)) and points >= 2)):
        raise ValueError(f"points must be 'observed' or an integer >= 2 per decade, got {points!r}")
    sigma = float(positive(sigma, "", "sigma"))
    lr_sigma = float(positive(lr_sigma, "", "lr_sigma"))
    bins_per_decade = float(in_range(bins_per_decade, "", "bins_per_decade", 1.0, 100.0))
    n_grid = int(in_range(n_grid, "", "n_grid", 16, 100000))
    n_bootstrap = int(in_range(n_bootstrap, "", "n_bootstrap", 0, 1e6))
    if interval not in ("auto", "bootstrap", "profile"):
        raise ValueError(f"interval must be 'auto', 'bootstrap' or 'profile', got {interval!r}")
    if interval == "auto":
        interval = "bootstrap" if n_bootstrap > 0 or method == "scaling" else "profile"
    if interval == "profile" and method != "poisson":
        raise ValueError("a profile-likelihood interval needs method='poisson' (the scaling misfit is no likelihood)")
    if interval == "bootstrap" and n_bootstrap < 20:
        raise ValueError(f"a bootstrap interval needs n_bootstrap >= 20, got {n_bootstrap}")

    t_start = time.perf_counter()
    obs = _prepare_observed(observed, completeness)
    members, desc = resolve_library(library, runs)
    if d_pb_range is None:
        mass_d = max(obs.all_mass_diameter, obs.largest)
        d_pb_range = (0.9 * mass_d, 20.0 * mass_d)
    else:
        d_pb_range = tuple(float(v) for v in positive(d_pb_range, "m", "d_pb_range"))
        if len(d_pb_range) != 2 or not d_pb_range[0] < d_pb_range[1]:
            raise ValueError(f"d_pb_range must be (min, max) with min < max [m], got {d_pb_range}")
        if d_pb_range[1] < obs.largest:
            raise ValueError(f"d_pb_range max {d_pb_range[1] / 1e3:g} km is below the largest observed member "
                             f"({obs.largest / 1e3:g} km)")
    log_lo, log_hi = math.log10(d_pb_range[0]), math.log10(d_pb_range[1])
    grid = np.linspace(log_lo, log_hi, n_grid)

    tables = _Tables(members)
    fit = _Misfit(method, obs, tables, sigma=sigma, points=points, bins_per_decade=bins_per_decade,
                  lr_sigma=lr_sigma)
    idx = np.arange(len(members))
    shift_grid = np.stack([m.log_scale(10.0 ** grid) for m in members])
    grid_misfit = fit.evaluate(idx, shift_grid)

    best_log = _refine(fit, members, idx, grid, grid_misfit)
    shifts = np.array([[m.log_scale(10.0 ** b)] for m, b in zip(members, best_log)]).reshape(-1, 1)
    refined = fit.evaluate(idx, shifts)[:, 0]
    below = fit.below_resolution(idx, shifts)[:, 0]
    order = np.argsort(refined, kind="stable")
    best_value = float(refined[order[0]])
    step = grid[1] - grid[0]
    ranked = []
    for rank, i in enumerate(order):
        d_pb = 10.0 ** best_log[i]
        params = members[i].fit_parameters(d_pb)
        ranked.append(RunFit(rank + 1, members[i].name, d_pb, params["f"], float(refined[i]),
                             float(refined[i] - best_value), float(below[i]),
                             bool(best_log[i] <= log_lo + 0.5 * step or best_log[i] >= log_hi - 0.5 * step),
                             params))
    d_best = ranked[0].d_pb

    profile = grid_misfit.min(axis=0)
    profile_interval = None
    dispersion = 1.0
    if method == "poisson":
        dof = max(1, fit.n_obs.size + 1 - 2)  # fragment bins + the largest remnant, minus D_pb and the run
        dispersion = max(1.0, best_value / dof) if overdispersion else 1.0
        profile_interval = _profile_interval(fit, members, idx, grid, profile, math.log10(d_best), best_value,
                                             dispersion * stats.chi2.ppf(confidence, 1))

    boot = np.empty(0)
    boot_runs: Counter = Counter()
    boot_interval = None
    boot_evals = len(members) * n_grid * n_bootstrap
    if n_bootstrap:
        boot, boot_runs = _bootstrap(fit, members, idx, grid, shift_grid, obs, n_bootstrap, seed, progress)
        alpha = 1.0 - confidence
        boot_interval = tuple(float(v) for v in 10.0 ** np.quantile(np.log10(boot), [alpha / 2, 1 - alpha / 2]))

    how = interval
    interval = profile_interval if how == "profile" else boot_interval
    interval, interval_method, warnings = _widen(interval, how, obs, fit, members, idx, grid, profile, d_best,
                                                 best_value, dispersion * stats.chi2.ppf(confidence, 1),
                                                 profile_interval, d_pb_range)
    inputs = {
        "observed": getattr(obs.sfd, "source", "") or "diameters", "library": desc, "completeness_m": obs.completeness,
        "method": method, "runs": None if runs is None else list([runs] if isinstance(runs, str) else runs),
        "n_grid": n_grid, "points": points, "sigma_dex": sigma, "bins_per_decade": bins_per_decade,
        "lr_sigma_dex": lr_sigma,
        "n_bootstrap": n_bootstrap, "confidence": confidence, "seed": seed, "overdispersion": overdispersion,
        "interval": how,
        "version": _version(),
    }
    return InversionResult(d_best, interval, confidence, interval_method, method, tuple(ranked), obs.sfd, obs.completeness,
                           desc, 10.0 ** grid, profile, profile_interval, boot, boot_interval, dict(boot_runs),
                           tuple(d_pb_range), dispersion, obs.full, obs.all_mass_diameter,
                           {"evaluations": fit.evaluations, "bootstrap_evaluations": boot_evals,
                            "seconds": time.perf_counter() - t_start}, inputs, tuple(members), tuple(warnings))


def _version() -> str:
    try:
        from breakups import __version__
    except ImportError:  # pragma: no cover
        return "unknown"
    return __version__


def _widen(interval, how, obs, fit, members, idx, grid, profile, d_best, best_value, threshold, profile_interval,
           d_pb_range):
    """``(interval, interval_method, warnings)``: the interval widened where it is not to be trusted.

    * At most :data:`FEW_MEMBERS` members above completeness: a bootstrap over so few bodies misses
      the choice among runs; the interval becomes its envelope with the profile interval, where the
      misfit minimised over runs rises by ``threshold`` (chi^2_1 at the confidence level, times the
      Poisson dispersion).
    * The largest member holds a larger fraction of the observed mass than any run's largest
      remnant of its parent (a family no run makes): the interval is extended from the search
      range's lower end to the D_pb at which the run with the largest remnant matches it.
    """
    warnings = []
    n_above = int(round(obs.sfd.number[-1]))
    if n_above <= FEW_MEMBERS:
        head = f"only {n_above} members above the completeness limit (<= {FEW_MEMBERS})"
        if how == "profile":
            warnings.append(f"{head}: the profile interval spans every run within the misfit threshold; so few "
                            "bodies hardly tell the runs apart")
        else:
            envelope = profile_interval or _profile_interval(fit, members, idx, grid, profile, math.log10(d_best),
                                                             best_value, threshold)
            narrow = interval
            interval = (min(interval[0], envelope[0]), max(interval[1], envelope[1]))
            where = f"where some run's misfit is within {threshold:.3g} of the best"
            if interval == narrow:
                warnings.append(f"{head}: the {how} interval [{narrow[0] / 1e3:.4g}, {narrow[1] / 1e3:.4g}] km "
                                f"already spans the D_pb range {where}; so few bodies hardly tell the runs apart")
            else:
                warnings.append(f"{head}: the {how} interval [{narrow[0] / 1e3:.4g}, {narrow[1] / 1e3:.4g}] km is "
                                f"widened to [{interval[0] / 1e3:.4g}, {interval[1] / 1e3:.4g}] km, {where}: so few "
                                "bodies hardly tell the runs apart")
                how += "+profile"
    lr_fraction = (obs.largest / obs.all_mass_diameter) ** 3
    library_lr = max((m.family(d_best).largest_remnant / d_best) ** 3 for m in members)
    if lr_fraction > library_lr:
        reach = obs.largest / library_lr ** (1.0 / 3.0)
        narrow = interval
        interval = (min(interval[0], d_pb_range[0]), max(interval[1], reach))
        warnings.append(f"the largest member holds {100 * lr_fraction:.3g} % of the observed mass, more than any "
                        f"library run's largest remnant holds of its parent (at most {100 * library_lr:.3g} %): no run "
                        f"makes this family. The interval [{narrow[0] / 1e3:.4g}, {narrow[1] / 1e3:.4g}] km is widened "
                        f"to [{interval[0] / 1e3:.4g}, {interval[1] / 1e3:.4g}] km, from the lower end of the D_pb "
                        "search range to where that run's largest remnant matches the largest member; a library "
                        "with larger remnants (cratering events) is needed")
        how += "+largest-member"
    return interval, how, tuple(warnings)


def _refine(fit: _Misfit, members, idx, grid, grid_misfit, **replicate) -> np.ndarray:
    """Continuous best log10 D_pb for each member in ``idx``: Brent search around the grid minimum."""
    out = np.empty(len(idx))
    last = grid.size - 1
    for j, i in enumerate(idx):
        g = int(np.argmin(grid_misfit[j]))
        a, b = grid[max(g - 1, 0)], grid[min(g + 1, last)]
        member = members[i]

        def f(log_d, i=i, member=member):
            s = member.log_scale(np.array([10.0 ** log_d])).reshape(1, 1)
            return float(fit.evaluate(np.array([i]), s, **replicate)[0, 0])

        res = optimize.minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": 1e-6})
        out[j] = res.x if res.fun <= grid_misfit[j, g] else grid[g]
    return out


def _profile_interval(fit, members, idx, grid, profile, log_best, best_value, delta):
    """Where the profile misfit (minimised over runs) rises by ``delta`` on either side of the best D_pb."""
    def prof(log_d):
        s = np.stack([m.log_scale(np.array([10.0 ** log_d])) for m in members])
        return float(fit.evaluate(idx, s).min()) - best_value - delta

    ends = []
    for side in (-1, 1):
        nodes = grid[grid < log_best][::-1] if side < 0 else grid[grid > log_best]
        inner, edge = log_best, None
        for node in nodes:
            if profile[np.searchsorted(grid, node)] - best_value > delta and prof(node) > 0:
                edge = optimize.brentq(prof, min(inner, node), max(inner, node), xtol=1e-6)
                break
            inner = node
        ends.append(10.0 ** (edge if edge is not None else (grid[0] if side < 0 else grid[-1])))
    return (float(ends[0]), float(ends[1]))


def _bootstrap(fit: _Misfit, members, idx, grid, shift_grid, obs: _Observed, n_boot, seed, progress):
    """Poisson bootstrap over the observed members, refitting the whole library per replicate."""
    rng = np.random.default_rng(seed)
    mult = obs.multiplicity
    counts = rng.poisson(mult[None, :], size=(n_boot, mult.size)).astype(np.float64)
    counts[:, 0] = 1.0 + rng.poisson(max(mult[0] - 1.0, 0.0), size=n_boot)  # the largest remnant stays
    model = fit.model(idx, shift_grid)                    # (R, G, P)
    r, g, p = model.shape
    flat = model.reshape(r * g, p)
    reps = [fit.replicate(c) for c in counts]
    if fit.method == "scaling":
        y = np.stack([a for a, _ in reps])                # (B, P)
        w = np.stack([b for _, b in reps])
        top = fit.extra_term(idx, shift_grid).reshape(r * g)
        s = ((flat ** 2) @ w.T - 2.0 * flat @ (w * y).T + np.sum(w * y * y, axis=1)[None, :]) / fit.sigma ** 2
        s += top[:, None]
    else:
        n = np.stack([a for a, _ in reps])                # (B, bins)
        nlog = np.where(n > 0, n * np.log(np.where(n > 0, n, 1.0)), 0.0)
        s = 2.0 * (flat.sum(axis=1)[:, None] - n.sum(axis=1)[None, :] + nlog.sum(axis=1)[None, :]
                   - np.log(flat) @ n.T) + fit.extra_term(idx, shift_grid).reshape(r * g)[:, None]
    s = s.reshape(r, g, n_boot)
    out = np.empty(n_boot)
    best_runs: Counter = Counter()
    for b in range(n_boot):
        sb = s[:, :, b]
        per_run = sb.min(axis=1)
        cand = np.argsort(per_run)[:3]
        a, wts = reps[b]
        replicate = {"y_obs": a, "weight": wts} if fit.method == "scaling" else {"n_obs": a}
        logs = _refine(fit, members, cand, grid, sb[cand], **replicate)
        vals = [float(fit.evaluate(np.array([i]), members[i].log_scale(np.array([10.0 ** lg])).reshape(1, 1),
                                   **replicate)[0, 0]) for i, lg in zip(cand, logs)]
        k = int(np.argmin(vals))
        out[b] = 10.0 ** logs[k]
        best_runs[members[cand[k]].name] += 1
        if progress is not None:
            progress.update(b + 1)
    return out, best_runs


def plot_inversion(result: InversionResult, path: Path, *, top: int = 3) -> Path:
    """Observed cumulative SFD (all members and the fitted part) against the best model SFDs."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from breakups.plotting import log_axes

    obs = result.observed
    fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=120)
    full = result.observed_all if result.observed_all is not None else obs
    ax.step(full.diameter / 1e3, full.number, where="post", color="0.65", lw=1.0, label="observed, all members")
    ax.step(obs.diameter / 1e3, obs.number, where="post", color="k", lw=1.5,
            label=f"observed, D >= {result.completeness / 1e3:g} km (fitted)")
    ax.axvline(result.completeness / 1e3, color="0.6", ls=":", lw=1)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    d_lo = result.completeness / 2.0
    for k, fit in enumerate(result.ranked[:top]):
        fam = result.model(k)
        d_hi = max(fam.largest_remnant, obs.diameter[0])
        d = np.geomspace(d_lo, d_hi, 400)
        n = fam.curve.number(d)
        keep = n >= 0.5
        ax.plot(d[keep] / 1e3, n[keep], color=colours[k % len(colours)], lw=1.2,
                ls="-" if k == 0 else "--",
                label=f"#{fit.rank} {fit.name}: D_pb = {fit.d_pb / 1e3:.3g} km" + (f", f = {fit.f:.3g}" if math.isfinite(fit.f) else ""))
        res = fam.curve.resolved_min
        if res > d_lo:  # below this the model is extrapolated
            ax.plot([res / 1e3], [fam.curve.number(res)], marker="o", ms=4, mfc="none", color=colours[k % len(colours)])
    ax.plot([], [], marker="o", ms=4, mfc="none", ls="none", color="0.3",
            label="smallest resolved model body (below: extrapolated)")
    if len(result.ranked) > top:
        ax.plot([], [], ls="none", label=f"{len(result.ranked) - top} worse-fitting runs: not drawn")
    log_axes(ax)
    ax.set_xlim(d_lo / 1e3, 1.3 * max(obs.diameter[0], max(result.model(k).largest_remnant
                                                           for k in range(min(top, len(result.ranked))))) / 1e3)
    ax.set_ylim(0.7, 3.0 * full.number[np.searchsorted(-full.diameter, -d_lo, side="right") - 1])
    ax.set_xlabel("D [km]")
    ax.set_ylabel("N(>=D)")
    lo, hi = result.interval
    ax.set_title(f"{result.method} fit: D_pb = {result.d_pb / 1e3:.3g} km "
                 f"[{lo / 1e3:.3g}, {hi / 1e3:.3g}] ({100 * result.confidence:.0f} %, {result.interval_method})",
                 fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(True, which="both", alpha=0.2)
    fig.tight_layout()
    from breakups.atomic import save_figure

    return save_figure(fig, path)
