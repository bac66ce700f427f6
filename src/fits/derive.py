"""Re-derive parametric relations from a table of simulated breakups (our own catalogs).

Refits the uncertain coefficients of the Sevecek et al. (2017) forms, Eqs. (21), (23), (24),
to measured (x = Q_eff/Q*_D, v_imp, M_lr/M_tot, M_lf/M_tot, q) with scipy.optimize.curve_fit,
keeping the fixed constants of the paper. The result is a :class:`~fits.relations.Sevecek2017`
with the new coefficients, usable (and registrable) like any other relation.

:func:`derive_from_summary` does it for the summary table of a sweep (``breakups sweep``), with
uncertainties from the scatter over impact angles; ``fits.relations.get("derived:DIR/summary.csv")``
gives its relation by name. :func:`compare_forms` fits alternative forms with free coefficients
next to the paper's and compares them (RMS, AIC, BIC).
"""
from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.optimize import curve_fit

from fits.relations import Sevecek2017, Sevecek2017Coefficients
from fits.units import to_si


@dataclass(frozen=True)
class DerivedRelation:
    """A refitted relation, the 1-sigma errors of its coefficients and the points used per quantity."""

    relation: Sevecek2017
    errors: dict
    n_points: dict


#: the coefficients of :class:`Sevecek2017Coefficients` that each quantity's equation carries
COEFFICIENTS = {"largest_remnant": ("lr_a", "lr_b"), "largest_fragment": ("lf_a", "lf_b", "lf_c"),
                "slope": ("q_v", "q_x")}


def refit_sevecek2017(x, v_imp, largest_remnant=None, largest_fragment=None, slope=None,
                      start=None, sigma: dict | None = None, **policies) -> DerivedRelation:
    """Fit Eqs. (23) (lr_a, lr_b), (24) (lf_a, lf_b, lf_c) and (21) (q_v, q_x) to measured outcomes.

    ``x`` = Q_eff/Q*_D and ``v_imp`` [m/s] per run; each quantity is optional (None keeps the
    paper's coefficients for it) and NaN entries are skipped (e.g. M_lr of runs without a
    largest remnant). Masses are fitted in log10 (they span decades), q linearly.
    ``sigma``: {"largest_remnant" | "largest_fragment" | "slope": 1-sigma per run, in dex for the
    masses}; the errors then follow from these (absolute sigma), else from the residuals.
    ``start``: the :class:`Sevecek2017Coefficients` to start from (default the paper's), or a
    sequence of them: each quantity is fitted from each start and the least (weighted) sum of
    squares is kept, since Eq. (23) has a plateau (lr_b -> inf drops its speed term) on which a
    fit from one start can stop. The fixed constants are taken from the first start.
    ``policies`` go to the returned :class:`Sevecek2017` (v_policy, x_policy).
    """
    x = np.asarray(to_si(x, "", "x"), float)
    v = np.asarray(to_si(v_imp, "m/s", "v_imp"), float) / 1e3
    if x.shape != v.shape or x.ndim != 1:
        raise ValueError("x and v_imp must be 1-D arrays of one length")
    if np.any(~np.isfinite(x) | (x <= 0)) or np.any(~np.isfinite(v) | (v <= 0)):
        raise ValueError("x must be finite and > 0, v_imp finite and > 0 m/s")
    starts = ([Sevecek2017Coefficients()] if start is None else
              [start] if isinstance(start, Sevecek2017Coefficients) else list(start))
    k = starts[0]
    errors, counts = {}, {}

    def fit(y, names, model, log):
        nonlocal k
        if y is None:
            return
        y = np.asarray(y, float)
        if y.shape != x.shape:
            raise ValueError(f"each measured quantity must have the shape of x, got {y.shape}")
        ok = _usable(y, log)
        if np.count_nonzero(ok) < len(names) + 1:
            raise ValueError(f"need at least {len(names) + 1} finite points to fit {names}, got {np.count_nonzero(ok)}")
        target = np.log10(y[ok]) if log else y[ok]

        def f(_, *p):
            rel = Sevecek2017(replace(k, **dict(zip(names, p))), v_policy="extrapolate")
            with np.errstate(over="ignore"):  # trial coefficients far out: exp -> inf gives M = 0, floored below
                out = getattr(rel, model)(x[ok], v[ok] * 1e3)
            return np.log10(np.maximum(out, 1e-300)) if log else out

        sig = None if sigma is None or model not in sigma else np.broadcast_to(np.asarray(sigma[model], float),
                                                                              x.shape)[ok]
        best, failure = None, None
        for s in starts:
            with warnings.catch_warnings(record=True) as caught:  # kept for the fit that wins
                warnings.simplefilter("always")
                try:
                    popt, pcov = curve_fit(f, np.zeros(np.count_nonzero(ok)), target,
                                           p0=[getattr(s, n) for n in names], sigma=sig,
                                           absolute_sigma=sig is not None, maxfev=20000)
                except RuntimeError as exc:  # did not converge from this start
                    failure = exc
                    continue
            cost = np.sum(((f(None, *popt) - target) / (1.0 if sig is None else sig)) ** 2)
            if best is None or cost < best[0]:
                best = (cost, popt, pcov, caught)
        if best is None:
            raise ValueError(f"the fit of {names} did not converge from any start: {failure}")
        _, popt, pcov, caught = best
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        k = replace(k, **dict(zip(names, map(float, popt))))
        errors.update(zip(names, map(float, np.sqrt(np.diag(pcov)))))
        counts[model] = int(np.count_nonzero(ok))

    fit(largest_remnant, COEFFICIENTS["largest_remnant"], "largest_remnant", True)
    fit(largest_fragment, COEFFICIENTS["largest_fragment"], "largest_fragment", True)
    fit(slope, COEFFICIENTS["slope"], "slope", False)
    return DerivedRelation(Sevecek2017(k, **policies), errors, counts)


_QUANTITIES = (("largest_remnant", "m_lr", True), ("largest_fragment", "m_lf", True), ("slope", "q", False))


def _usable(y, log):
    """The entries of ``y`` a fit can use: finite, and > 0 where fitted in log10."""
    y = np.asarray(y, float)
    return np.isfinite(y) & ((y > 0) if log else True)


#: a largest fragment of fewer particles than this is not resolved (the catalog's SFD fit window)
LF_MIN_PARTICLES = 8


def sweep_resolution(summary) -> int | None:
    """n_target of a sweep, from the grid.toml that ``breakups sweep`` writes next to its
    summary.csv; None where there is none (a table, or a summary without its grid)."""
    from breakups.settings import read_toml

    if isinstance(summary, Mapping):
        return None
    grid = Path(summary).with_name("grid.toml")
    if not grid.is_file():
        return None
    n_target = read_toml(grid, "a TOML grid file")[0].get("run", {}).get("n_target")
    return None if n_target is None else int(n_target)


def resolution_floor(summary, lf_min_particles: int = LF_MIN_PARTICLES) -> float | None:
    """The smallest resolved M_lf/M_pb of a sweep: ``lf_min_particles`` target particles,
    lf_min_particles / n_target (:func:`sweep_resolution`); None where n_target is not known."""
    n_target = sweep_resolution(summary)
    return None if n_target is None else lf_min_particles / n_target


def _finished_runs(summary, floor="auto"):
    """The finished runs of a sweep summary (a summary.csv path, or read_summary's {column: array}):
    (label, table, done mask, x, v_imp [m/s], {model: values}).
    x = Q_eff/Q*_D; M_lr, M_lf are taken from fractions of M_pb to fractions of
    M_tot = M_pb (1 + (d/D_pb)^3) (equal densities). M_lf below ``floor`` (fraction of M_pb;
    "auto": :func:`resolution_floor`; None: none) is unresolved and left out (NaN)."""
    from breakups.summary import read_summary

    label, s = ("summary table", summary) if isinstance(summary, Mapping) else (summary, read_summary(summary))
    floor = resolution_floor(summary) if floor == "auto" else floor
    done = np.asarray(s["status"]) == "done"
    if np.count_nonzero(done) < 4:
        raise ValueError(f"{label}: {np.count_nonzero(done)} finished run(s); need at least 4 to fit a relation")
    x, v = np.asarray(s["q_eff_ratio"], float)[done], np.asarray(s["v_imp"], float)[done]
    to_tot = 1.0 / (1.0 + (np.asarray(s["d_proj"], float)[done] / np.asarray(s["d_pb"], float)[done]) ** 3)
    m_lf = np.asarray(s["m_lf"], float)[done]
    if floor is not None:
        m_lf = np.where(m_lf >= floor, m_lf, np.nan)
    data = {"largest_remnant": np.asarray(s["m_lr"], float)[done] * to_tot,
            "largest_fragment": m_lf * to_tot,
            "slope": np.asarray(s["q"], float)[done]}
    return label, s, done, x, v, data


def _fittable(label, data):
    """{model: values, or None with fewer than 4 usable}: what the paper's forms are fitted to."""
    fitted = {m: data[m] if np.count_nonzero(_usable(data[m], log)) > 3 else None for m, _, log in _QUANTITIES}
    if all(y is None for y in fitted.values()):
        raise ValueError(f"{label}: no quantity (m_lr, m_lf, q) has 4 finite values to fit")
    return fitted


def derive_from_summary(path, lf_floor="auto", **policies) -> DerivedRelation:
    """Refit Eqs. (21), (23), (24) to the finished runs of a sweep's summary.csv (``breakups sweep``).

    x = Q_eff/Q*_D (Eq. 20); M_lr, M_lf are taken from fractions of M_pb to fractions of
    M_tot = M_pb (1 + (d/D_pb)^3) (equal densities). Runs whose largest fragment is unresolved,
    M_lf/M_pb below ``lf_floor`` (default "auto": 8 particles, :func:`resolution_floor`; None
    keeps all), are left out of Eq. (24): at N = 1e4 a cratering run's M_lf is one particle.
    As in the paper, the uncertainties come from the scatter over impact angles: a first fit
    gives the residuals, their standard deviation among the runs of one (d_proj, v_imp)
    (different phi) is each run's sigma (groups of one run take the pooled value), and the
    final fit uses these sigmas (absolute), started from the first fit and from the paper's
    coefficients (the better is kept). ``policies``: v_policy,
    x_policy of the returned relation.
    """
    label, s, done, x, v, data = _finished_runs(path, lf_floor)
    fitted = _fittable(label, data)
    first = refit_sevecek2017(x, v, **fitted, **policies)
    groups = np.unique(np.column_stack([s["d_proj"][done], v]), axis=0, return_inverse=True)[1].ravel()
    sigma = {}
    for model, _, log in _QUANTITIES:
        y = fitted[model]
        if y is None:
            continue
        pred = getattr(first.relation, model)(x, v)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.log10(y) - np.log10(pred) if log else y - pred
        scatter = _scatter_over_angles(r, groups)
        if scatter is not None:
            sigma[model] = scatter
    if not sigma:
        return first  # no scatter to weigh by (e.g. one angle per scene)
    return refit_sevecek2017(x, v, **fitted, start=(first.relation.coefficients, Sevecek2017Coefficients()),
                             sigma=sigma, **policies)


def coefficient_table(derived: DerivedRelation) -> str:
    """The refitted coefficients of Eqs. (21), (23), (24) next to the paper's, as a Markdown table:
    coefficient, the paper's value and stated range (:data:`~fits.relations.SEVECEK2017_RANGES`),
    ours with its 1-sigma error and the number of runs it was fitted to ("paper's" where a
    quantity was not fitted), and whether ours lies inside the paper's range."""
    from fits.relations import SEVECEK2017_RANGES

    paper, ours = Sevecek2017Coefficients(), derived.relation.coefficients
    fitted_by = {name: model for model, names in COEFFICIENTS.items() for name in names}
    lines = ["| coefficient | paper (range) | ours (1 sigma) | runs | inside the paper's range |",
             "|---|---|---|---|---|"]
    for name, (lo, hi) in SEVECEK2017_RANGES.items():
        model = fitted_by[name]
        head = f"| {name} | {getattr(paper, name):g} ({lo:g} to {hi:g}) |"
        if name not in derived.errors:
            lines.append(f"{head} paper's (not fitted) | 0 | |")
            continue
        value, err = getattr(ours, name), derived.errors[name]
        inside = "yes" if lo <= value <= hi else "no"
        lines.append(f"{head} {value:.4g} +- {err:.2g} | {derived.n_points[model]} | {inside} |")
    return "\n".join(lines)


def runs_table(summary) -> str:
    """The runs of a sweep (a summary.csv path, or read_summary's {column: array}) as a Markdown
    table in the paper's units: d [km], v_imp [km/s], phi [deg], Q/Q*_D, Q_eff/Q*_D, M_lr/M_pb,
    M_lf/M_pb, q, fragments, status and wall time [s]."""
    from breakups.summary import read_summary

    s = summary if isinstance(summary, Mapping) else read_summary(summary)
    lines = ["| run | d [km] | v_imp [km/s] | phi [deg] | Q/Q*_D | Q_eff/Q*_D | M_lr/M_pb | M_lf/M_pb | q | "
             "fragments | status | wall [s] |", "|---|" + "---|" * 11]
    for i in range(s["name"].size):
        q = "n/a" if not np.isfinite(s["q"][i]) else f"{s['q'][i]:.2f}"
        lines.append(f"| {s['name'][i]} | {s['d_proj'][i] / 1e3:.3f} | {s['v_imp'][i] / 1e3:g} | {s['phi'][i]:g} | "
                     f"{s['q_ratio'][i]:.3g} | {s['q_eff_ratio'][i]:.3g} | {s['m_lr'][i]:.4f} | "
                     f"{s['m_lf'][i]:.2e} | {q} | {s['n_fragments'][i]} | {s['status'][i]} | "
                     f"{s['wall_s'][i]:.0f} |")
    return "\n".join(lines)


def _scatter_over_angles(r, groups):
    """Per run: the standard deviation of the residuals ``r`` within its group (runs differing only
    in phi); groups with fewer than 2 finite residuals get the pooled value. None if all are 0."""
    out = np.full(r.shape, np.nan)
    ss = dof = 0.0
    for g in np.unique(groups):
        sel = (groups == g) & np.isfinite(r)
        if np.count_nonzero(sel) >= 2:
            out[groups == g] = np.std(r[sel], ddof=1)
            ss, dof = ss + np.sum((r[sel] - r[sel].mean()) ** 2), dof + np.count_nonzero(sel) - 1
    if dof == 0 or ss == 0:
        return None
    out[~np.isfinite(out) | (out == 0)] = np.sqrt(ss / dof)
    return out



# --------------------------------------------------------------------------------------------
# Alternative forms. v is in km/s inside them, x = Q_eff/Q*_D; the masses are modelled in log10.
@dataclass(frozen=True)
class Form:
    """A functional form with free coefficients for one quantity (``m_lr``, ``m_lf``: log10 of the
    fraction of M_tot; ``q``: linear): ``model(x, v_kms, *params)`` in that space, the starting
    points tried (the best fit is kept: the broken forms have local minima) and the bounds."""

    name: str
    quantity: str
    params: tuple
    starts: tuple
    model: object
    bounds: tuple = (-np.inf, np.inf)


def _linear_then_power(x, x_b, c, eta):
    """1 - x/2 below x_b, c x^eta above, in log10 (the linear law reaches 0 only at x = 2)."""
    return np.log10(np.where(x < x_b, 1.0 - 0.5 * np.minimum(x, x_b), c * np.power(x, eta)))


def _sfd_k(t, q1, q2):
    from fits.sfd import two_slope_K

    return two_slope_K(t, q1, q2, k=10.0)


#: The alternatives to Eqs. (21), (23), (24) that :func:`compare_forms` fits by default.
#:
#: M_lr (fraction of M_tot, fitted in log10):
#:
#: * ``linear_break``: the linear law M_lr = 1 - x/2, the straight line from M_lr = 1 at x = 0
#:   through M_lr = 1/2 at Q*_D (the definition of Q*_D of Benz & Asphaug 1999, Icarus 142, 5),
#:   which Morbidelli et al. (2009, Icarus 204, 558) use below x = 1 (they go on linearly with
#:   slope -0.35 above, :class:`fits.relations.Morbidelli2009`), here continued above
#:   a free break x_b by a power law of free slope s, continuous at x_b:
#:   (1 - x_b/2) (x/x_b)^-s. Speed-independent, as these laws are. 2 parameters.
#: * ``leinhardt_stewart2012``: the universal law of Leinhardt & Stewart (2012, ApJ 745, 79),
#:   -0.5 (x - 1) + 0.5 below x = 1.8, and their super-catastrophic power law C x^eta above
#:   (they give eta = -1.5 and C = 0.1 * 1.8^1.5, continuous); C and eta free. Their x is
#:   Q_R/Q*_RD, here Q_eff/Q*_D. 2 parameters.
#: * ``logistic_v``: 1 / (1 + 10^(w (log10 x - c0 - c1 (v - 5)))), a logistic in log10 x whose
#:   centre (the x of M_lr = 1/2) moves with speed. Eq. (23) is itself of this type,
#:   1 / (1 + A(v) x^beta(v)), with four constants fixed (56, 0.8, 8, 0.7); here the width is one
#:   free constant and the centre linear in v. 3 parameters.
#:
#: M_lf (fraction of M_tot, in log10):
#:
#: * ``power_law_v``: log10 M_lf = a + b log10 x + c (v - 5): the power law in x of Morbidelli
#:   et al. (2009) and Vernazza et al. (2018, A&A 618, A154) below their turnover (8e-3 x and
#:   8e-3 x^1.4), with a speed term, since Eq. (24) falls with v. 3 parameters.
#: * ``broken_power_law_v``: log10 M_lf = a + c (v - 5) + K(log10 x - log10 x_0), K the smooth
#:   two-slope function of Eq. (17) (``fits.sfd.two_slope_K``) with slopes q1 above and q2 below
#:   the break x_0, and k = 10 fixed as the paper fixes it for Eq. (17): M_lf rises with x in
#:   cratering and must fall in the super-catastrophic regime (the paper, below Eq. 24). 5 parameters.
#:
#: q (linear):
#:
#: * ``linear_logx_v``: q = a + b log10 x + c (v - 5), the simplest form with the trends of
#:   Fig. 4: q flattens with x, and its level depends on v. 3 parameters.
ALTERNATIVE_FORMS = (
    Form("linear_break", "m_lr", ("x_b", "s"), ((1.0, 1.5), (0.3, 1.0), (1.8, 2.0)),
         lambda x, v, x_b, s: _linear_then_power(x, x_b, (1 - 0.5 * x_b) * x_b ** s, -s),
         ((0.01, 0.0), (1.99, 20.0))),
    Form("leinhardt_stewart2012", "m_lr", ("C", "eta"), ((0.1 * 1.8 ** 1.5, -1.5), (0.5, -0.5)),
         lambda x, v, c, eta: _linear_then_power(x, 1.8, c, eta), ((1e-6, -20.0), (100.0, 5.0))),
    Form("logistic_v", "m_lr", ("w", "c0", "c1"), ((1.0, 0.0, 0.2), (2.0, 0.5, 0.0)),
         lambda x, v, w, c0, c1: -np.log10(1.0 + 10.0 ** np.minimum(w * (np.log10(x) - c0 - c1 * (v - 5.0)), 300.0))),
    Form("power_law_v", "m_lf", ("a", "b", "c"), ((-2.0, 0.5, 0.0),),
         lambda x, v, a, b, c: a + b * np.log10(x) + c * (v - 5.0)),
    Form("broken_power_law_v", "m_lf", ("a", "c", "q1", "q2", "log10_x0"),
         ((-2.0, 0.0, -1.0, 1.0, 0.0), (-2.0, 0.0, -0.5, 0.5, -1.0), (-2.0, 0.0, -1.0, 0.5, 0.7)),
         lambda x, v, a, c, q1, q2, lx0: a + c * (v - 5.0) + _sfd_k(np.log10(x) - lx0, q1, q2),
         ((-np.inf, -np.inf, -np.inf, -np.inf, -2.5), (np.inf, np.inf, np.inf, np.inf, 1.5))),
    Form("linear_logx_v", "q", ("a", "b", "c"), ((-3.0, 0.5, 0.0),),
         lambda x, v, a, b, c: a + b * np.log10(x) + c * (v - 5.0)),
)

#: the paper's form of each quantity and its free coefficients (:func:`refit_sevecek2017`)
_PAPER_FORMS = {"m_lr": ("sevecek2017_eq23", ("lr_a", "lr_b")), "m_lf": ("sevecek2017_eq24", ("lf_a", "lf_b", "lf_c")),
                "q": ("sevecek2017_eq21", ("q_v", "q_x"))}


@dataclass(frozen=True)
class FormFit:
    """One form fitted to one quantity: ``n_params`` free coefficients (``params``) on ``n_points``
    runs; ``rms`` of the residuals (dex for m_lr, m_lf); ``aic``, ``bic`` of the Gaussian
    likelihood with the fitted variance (RSS/n, counted as one more parameter); ``d_aic``,
    ``d_bic``: this form's minus the paper's (negative: better than the paper's)."""

    quantity: str
    form: str
    n_params: int
    n_points: int
    rms: float
    aic: float
    bic: float
    d_aic: float
    d_bic: float
    params: dict


def _scores(residuals, n_params):
    n = residuals.size
    var = float(np.mean(residuals ** 2))
    minus_2lnl = n * (np.log(2 * np.pi * max(var, 1e-300)) + 1.0)
    k = n_params + 1  # the variance
    return np.sqrt(var), minus_2lnl + 2 * k, minus_2lnl + k * np.log(n)


def _fit_form(form, x, v, y):
    """Least squares of ``form`` to y (in its space) over the runs; the best of its starts."""
    from scipy.optimize import OptimizeWarning

    best = None
    for p0 in form.starts:
        try:
            with warnings.catch_warnings():  # the covariance is not used
                warnings.simplefilter("ignore", OptimizeWarning)
                popt, _ = curve_fit(lambda _, *p: form.model(x, v, *p), np.zeros(x.size), y, p0=p0,
                                    bounds=form.bounds, method="trf", max_nfev=20000)
        except RuntimeError:  # did not converge from this start
            continue
        rss = float(np.sum((y - form.model(x, v, *popt)) ** 2))
        if np.isfinite(rss) and (best is None or rss < best[0]):
            best = (rss, popt)
    if best is None:
        raise ValueError(f"{form.quantity}: the form {form.name} did not converge from any start")
    return best[1]


def compare_forms(summary, quantities=("m_lr", "m_lf", "q"), forms=ALTERNATIVE_FORMS,
                  lf_floor="auto") -> list[FormFit]:
    """Fit the paper's forms and ``forms`` (:data:`ALTERNATIVE_FORMS`) to the finished runs of a
    sweep summary (a summary.csv path, or read_summary's {column: array}) and score them.

    The runs, x = Q_eff/Q*_D, the M_pb -> M_tot conversion and the usable points (finite; > 0 for
    the masses) and the unresolved M_lf left out (``lf_floor``) are those of
    :func:`derive_from_summary`; the paper's forms are its first,
    unweighted fit (:func:`refit_sevecek2017` of every quantity with 4 usable points). Every form
    is fitted unweighted, by least squares in log10 for m_lr and m_lf and linearly for q, so that
    all are scored alike: the RMS residual and AIC = -2 ln L + 2k, BIC = -2 ln L + k ln n of the
    Gaussian likelihood with the fitted variance (k = coefficients + 1). A BIC lower by more than
    about 10 is strong evidence for a form (Kass & Raftery 1995). Returns one :class:`FormFit` per
    (quantity, form), the paper's form first. A quantity with fewer usable runs than its largest
    form's coefficients + 2 (the variance, and one degree of freedom left) is a one-line
    ValueError naming it. The forms, and why these:
    :data:`ALTERNATIVE_FORMS`.
    """
    label, _, _, x, v, data = _finished_runs(summary, lf_floor)
    models = {col: (model, log) for model, col, log in _QUANTITIES}
    unknown = [q for q in quantities if q not in models]
    if unknown:
        raise ValueError(f"unknown quantity {unknown[0]!r}; choose from m_lr, m_lf, q")
    ok = {col: _usable(data[m], log) for col, (m, log) in models.items()}
    for col in quantities:
        most = max([len(_PAPER_FORMS[col][1])] + [len(f.params) for f in forms if f.quantity == col])
        if np.count_nonzero(ok[col]) < most + 2:
            raise ValueError(f"{label}: {col} has {np.count_nonzero(ok[col])} usable run(s); its forms need at least "
                             f"{most + 2} (up to {most} coefficients and the variance, and one more)")
    from scipy.optimize import OptimizeWarning

    with warnings.catch_warnings():  # only the coefficients are used, not their covariance
        warnings.simplefilter("ignore", OptimizeWarning)
        paper = refit_sevecek2017(x, v, **_fittable(label, data)).relation
    out = []
    for col in quantities:
        model, log = models[col]
        sel = ok[col]
        y = np.log10(data[model][sel]) if log else data[model][sel]
        pred = getattr(paper, model)(x[sel], v[sel])
        name, names = _PAPER_FORMS[col]
        fits = [(name, len(names), y - (np.log10(pred) if log else pred),
                 {n: getattr(paper.coefficients, n) for n in names})]
        for form in (f for f in forms if f.quantity == col):
            popt = _fit_form(form, x[sel], v[sel] / 1e3, y)
            fits.append((form.name, len(form.params), y - form.model(x[sel], v[sel] / 1e3, *popt),
                         dict(zip(form.params, map(float, popt)))))
        _, aic0, bic0 = _scores(fits[0][2], len(names))
        for name, k, r, params in fits:
            rms, aic, bic = _scores(r, k)
            out.append(FormFit(col, name, k, r.size, rms, aic, bic, aic - aic0, bic - bic0, params))
    return out


def format_comparison(fits) -> str:
    """The :func:`compare_forms` results as a text table, one line per (quantity, form)."""
    lines = [f"{'quantity':8} {'form':22} {'k':>2} {'n':>4} {'rms':>8} {'AIC':>8} {'BIC':>8} {'dAIC':>7} {'dBIC':>7}"
             "  coefficients (dAIC, dBIC: minus the paper's form; rms in dex for m_lr, m_lf)"]
    for f in fits:
        coefficients = " ".join(f"{k}={v:.4g}" for k, v in f.params.items())
        lines.append(f"{f.quantity:8} {f.form:22} {f.n_params:2d} {f.n_points:4d} {f.rms:8.4f} {f.aic:8.1f} "
                     f"{f.bic:8.1f} {f.d_aic:7.1f} {f.d_bic:7.1f}  {coefficients}")
    return "\n".join(lines)


def _n_label(summary) -> str | None:
    """'N = 1e5' for a sweep of n_target 100000 (:func:`sweep_resolution`); None where not known."""
    n = sweep_resolution(summary)
    if n is None:
        return None
    mantissa, exponent = f"{n:.2e}".split("e")
    return f"N = {float(mantissa):g}e{int(exponent)}"


#: the quantities a resolution comparison shifts, and whether the shift is in dex (log10 ratio)
_SHIFTED = (("m_lr", True), ("m_lf", True), ("q", False))


def resolution_shifts(summary, other) -> list[dict]:
    """How the runs of a sweep move at another resolution: the runs finished in both ``summary``
    and ``other`` (summary.csv paths; the same scenes, matched by name), in the order of
    ``summary``. Per run: name, q_eff_ratio, v_imp, and for m_lr, m_lf, q the two values (``col``,
    ``col + "_other"``) and ``col + "_shift"``: log10(other / ours) in dex for the masses,
    other - ours for q; NaN where either run lacks the value, and for M_lf where either is below
    its sweep's :func:`resolution_floor` (then ``m_lf_unresolved`` is True): a move between two
    floors of a few particles measures the resolution, not the breakup."""
    from breakups.summary import read_summary

    a, b = read_summary(summary), read_summary(other)
    floors = (resolution_floor(summary), resolution_floor(other))
    rows = {n: i for i, n in enumerate(b["name"]) if b["status"][i] == "done"}
    out = []
    for i in np.flatnonzero(a["status"] == "done"):
        j = rows.get(a["name"][i])
        if j is None:
            continue
        for col in ("d_pb", "d_proj", "v_imp", "phi"):
            if not np.isclose(a[col][i], b[col][j], rtol=1e-9, atol=0.0):
                raise ValueError(f"{other}: run {a['name'][i]} has {col} = {b[col][j]:g}, "
                                 f"{summary} has {a[col][i]:g}: not the same scene")
        row = {"name": str(a["name"][i]), "q_eff_ratio": float(a["q_eff_ratio"][i]), "v_imp": float(a["v_imp"][i])}
        for col, dex in _SHIFTED:
            x, y = float(a[col][i]), float(b[col][j])
            ok = bool(np.all(_usable([x, y], dex)))
            if col == "m_lf":
                row["m_lf_unresolved"] = any(f is not None and m < f for m, f in zip((x, y), floors))
                ok = ok and not row["m_lf_unresolved"]
            row.update({col: x, f"{col}_other": y,
                        f"{col}_shift": (np.log10(y / x) if dex else y - x) if ok else np.nan})
        out.append(row)
    if not out:
        raise ValueError(f"{summary} and {other} have no finished run in common (runs are matched by name)")
    return out


def resolution_table(summary, other) -> str:
    """:func:`resolution_shifts` as a Markdown table (M_lr/M_pb, M_lf/M_pb and q at both
    resolutions and their shifts; "unresolved" where an M_lf is below its sweep's floor), with
    the RMS shift of each quantity over the runs that have it."""
    shifts = resolution_shifts(summary, other)
    n1, n2 = (_n_label(p) or Path(p).parent.name for p in (summary, other))
    fmt = {"m_lr": "{:.3f}", "m_lf": "{:.2e}", "q": "{:.2f}"}

    def value(x, col):
        return "n/a" if not np.isfinite(x) else fmt[col].format(x)

    lines = ["| run | Q_eff/Q*_D | M_lr/M_pb | shift [dex] | M_lf/M_pb | shift [dex] | q | shift |",
             "|---|" + "---|" * 7]
    for r in shifts:
        cells = [r["name"], f"{r['q_eff_ratio']:.3g}"]
        for col, _ in _SHIFTED:
            shift = r[f"{col}_shift"]
            cells += [f"{value(r[col], col)} -> {value(r[col + '_other'], col)}",
                      f"{shift:+.2f}" if np.isfinite(shift) else
                      "unresolved" if col == "m_lf" and r["m_lf_unresolved"] else "n/a"]
        lines.append("| " + " | ".join(cells) + " |")
    rms = []
    for col, dex in _SHIFTED:
        s = np.array([r[f"{col}_shift"] for r in shifts])
        s = s[np.isfinite(s)]
        unit = " dex" if dex else ""
        rms.append(f"{col} {np.sqrt(np.mean(s ** 2)):.2f}{unit} ({s.size} runs)" if s.size else f"{col}: no run has it at both")
    return "\n".join([f"From {n1} ({summary}) to {n2} ({other}), {len(shifts)} runs in both:", ""] + lines +
                     ["", "RMS shift: " + ", ".join(rms)])


_PANELS = (("m_lr", "largest_remnant", "M_lr / M_pb", "Mlr"), ("m_lf", "largest_fragment", "M_lf / M_pb", "Mlf"),
           ("q", "slope", "q", "q"))
#: what a finished run without a value in a column of the summary lacks
_MISSING = {"m_lr": "a largest remnant", "m_lf": "a fragment besides the largest remnant", "q": "a fitted q"}


def plot_summary(summary, path, relation="sevecek2017", digitised=None, against=None) -> dict:
    """Fig. 4-like panels of a sweep (a summary.csv): M_lr/M_pb, M_lf/M_pb and q of its finished
    runs against Q_eff/Q*_D, coloured by speed, over ``relation``'s curves per speed (fractions of
    M_tot, within 0.6 % of M_pb on the paper's grid) and, with ``digitised`` (a folder holding
    ``sevecek2017_Fig4_{Mlr,Mlf,q}.dat``), the paper's digitised points. With ``against`` (the
    summary.csv of the same scenes at another resolution), the runs in both are drawn again at
    that resolution, as stars joined to ours: the resolution error bars
    (:func:`resolution_shifts`). Writes a PNG to ``path``.

    Returns {column: distance of our points to the digitised ones} (empty without them): the RMS
    over our points of the distance to the nearest digitised point in (log10 x, log10 y), y
    linear for q.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import breakups
    from breakups.plotting import log_axes
    from breakups.summary import read_summary
    from fits import relations

    s = read_summary(summary)
    rel = relations.get(relation)
    done = s["status"] == "done"
    speeds = np.unique(s["v_imp"][done])
    colours = plt.cm.viridis(np.linspace(0, 0.9, max(len(speeds), 1)))
    fig, axes = plt.subplots(3, 1, figsize=(6.5, 8), sharex=True)
    xs = np.logspace(-2, np.log10(20.0), 300)
    distances, floor = {}, resolution_floor(summary)
    shifts = [] if against is None else resolution_shifts(summary, against)
    other_label = None if against is None else _n_label(against) or Path(against).parent.name
    for ax, (col, method, label, dat) in zip(axes, _PANELS):
        log_y = col != "q"
        for v, colour in zip(speeds, colours):
            ax.plot(xs, getattr(rel, method)(xs, v), color=colour, lw=0.8)
            sel = done & (s["v_imp"] == v)
            ax.plot(s["q_eff_ratio"][sel], s[col][sel], "o", color=colour, ms=4, label=f"{v / 1e3:g} km/s")
        ours = done & np.isfinite(s[col]) & ((s[col] > 0) if log_y else True)
        star_label = f"{other_label}, same scenes"
        for r in shifts:
            ends = np.array([r[col], r[col + "_other"]])
            drawable = _usable(ends, log_y)
            colour = colours[np.searchsorted(speeds, r["v_imp"])]
            if drawable.all():
                ax.plot([r["q_eff_ratio"]] * 2, ends, "-", color=colour, lw=1.2)
            if drawable[1]:
                ax.plot(r["q_eff_ratio"], r[col + "_other"], "*", mfc="none", color=colour, ms=9,
                        label=star_label)
                star_label = None  # one legend entry
        if digitised is not None:
            px, py = np.loadtxt(Path(digitised) / f"sevecek2017_Fig4_{dat}.dat")[1:].T  # row 1: calibration
            ax.plot(px, py, "s", mfc="none", color="0.4", ms=4, label="Fig. 4 (digitised)")
            if np.any(ours):
                distances[col] = fig4_distance(s["q_eff_ratio"][ours], s[col][ours], px, py, log_y=log_y)
        notes = []
        if col == "m_lf" and floor is not None:
            notes.append(ax.axhline(floor, color="0.5", ls=":", lw=1,
                                    label=f"{LF_MIN_PARTICLES} particles: not fitted below"))
        missing = np.count_nonzero(done & ~ours)
        if missing:
            notes.append(ax.plot([], [], ls="none", label=f"{missing} runs without {_MISSING[col]}: not drawn")[0])
        if col != "m_lr" and notes:
            ax.legend(handles=notes, fontsize=7, loc="best")
        log_axes(ax, "xy" if log_y else "x")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3)
    unfinished = f" ({np.count_nonzero(~done)} unfinished, not drawn)" if np.any(~done) else ""
    where = Path(summary).parent.name + "/" + Path(summary).name
    also = f"\nstars: {len(shifts)} of them at {other_label}" if shifts else ""
    own = _n_label(summary)
    resolution = f" ({own})" if own else ""
    axes[0].set_title(f"{where}{resolution}: {np.count_nonzero(done)} runs{unfinished}{also}\n"
                      f"curves: {rel.name} (breakups {breakups.__version__})", fontsize=8)
    axes[-1].set_xlabel("Q_eff / Q*_D")
    fig.tight_layout()
    from breakups.atomic import save_figure

    save_figure(fig, path, dpi=120)
    return distances


def fig4_distance(x, y, px, py, *, log_y=True) -> float:
    """RMS over the points (x, y) of the distance to the nearest point of (px, py), in the plane
    (log10 x, log10 y) (``log_y`` False: y linear)."""
    f = np.log10 if log_y else (lambda a: np.asarray(a, float))
    a = np.column_stack([np.log10(x), f(y)])
    b = np.column_stack([np.log10(px), f(py)])
    nearest = np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2), axis=1)
    return float(np.sqrt(np.mean(nearest ** 2)))


def grid_sfds(directory, *, phi=None) -> list[dict]:
    """The fragment SFDs of a sweep's finished runs: per run of ``DIR/summary.csv`` (at impact
    angle ``phi`` [deg] if given) its row and ``diameter`` [m] / ``number`` (cumulative N(>=D),
    from the run's ``catalog.h5``, schema in docs/catalog.md)."""
    import h5py

    from breakups.summary import read_summary

    directory = Path(directory)
    s = read_summary(directory / "summary.csv")
    done = s["status"] == "done"
    if phi is not None:
        done &= np.isclose(s["phi"], float(to_si(phi, "deg", "phi")))
    runs = []
    for k in np.flatnonzero(done):
        with h5py.File(directory / "runs" / s["name"][k] / "catalog.h5", "r") as f:
            d = np.sort(f["fragments/diameter"][:])[::-1]
        runs.append({**{c: s[c][k] for c in s}, "diameter": d, "number": np.arange(1, d.size + 1)})
    return runs


def durda_match(q_ratio, v_imp, phi, library, *, law="benz_asphaug_1999"):
    """The run of a Durda et al. (2007) library (runs with ``sfd``, ``d_target``, ``d_proj``,
    ``v_imp``, ``phi``; :func:`collisional.family_data.load_sfd_library`) to compare with a
    breakup of Q/Q*_D = ``q_ratio`` at ``v_imp`` [m/s] and ``phi`` [deg], as the paper's Fig. 1
    does: among the runs at the nearest impact angle, the one nearest in log10 Q/Q*_D (Eq. 14 and
    ``law`` at the run's target size), then in speed. Returns (run, its Q/Q*_D)."""
    from fits.energy import impact_energy, qd_star

    runs = list(library)
    angle = min(abs(r.phi - phi) for r in runs)
    runs = [r for r in runs if abs(r.phi - phi) == angle]
    q = [impact_energy(r.d_target, r.d_proj, r.v_imp) / qd_star(r.d_target, law) for r in runs]
    key = [(round(abs(float(np.log10(qi / q_ratio))), 9), abs(r.v_imp - v_imp)) for r, qi in zip(runs, q)]
    best = min(range(len(runs)), key=key.__getitem__)
    return runs[best], q[best]


def plot_grid_sfds(directory, path, durda=None, *, phi=45.0, d_scale=10.0, law="benz_asphaug_1999") -> list[dict]:
    """Fig. 1-like panels of a sweep: the cumulative SFDs N(>=D) of its finished runs at impact
    angle ``phi``, one panel per projectile size (increasing downwards), coloured by speed; with
    ``durda`` (an SFD library of the Durda et al. 2007 100 km runs) each run's :func:`durda_match`
    drawn dashed with its diameters divided by ``d_scale``. Writes a PNG to ``path``; returns one
    dict per run (name, q_ratio, and the matched Durda run and its Q/Q*_D)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import breakups
    from breakups.atomic import save_figure
    from breakups.plotting import log_axes
    from fits.energy import impact_energy, qd_star

    runs = grid_sfds(directory, phi=phi)
    if not runs:
        raise ValueError(f"{Path(directory) / 'summary.csv'}: no finished run at phi = {phi} deg")
    sizes = np.unique([r["d_proj"] for r in runs])
    speeds = np.unique([r["v_imp"] for r in runs])
    colours = dict(zip(speeds, plt.cm.viridis(np.linspace(0, 0.9, len(speeds)))))
    fig, axes = plt.subplots(len(sizes), 1, figsize=(5.5, 2.2 * len(sizes) + 0.8), sharex=True, squeeze=False)
    matches = []
    for ax, d in zip(axes[:, 0], sizes):
        for r in (r for r in runs if r["d_proj"] == d):
            q = impact_energy(r["d_pb"], r["d_proj"], r["v_imp"]) / qd_star(r["d_pb"], law)
            c = colours[r["v_imp"]]
            ax.step(r["diameter"] / 1e3, r["number"], where="post", color=c, lw=1.0,
                    label=f"{r['v_imp'] / 1e3:g} km/s, Q/Q*_D = {q:.2g}")
            match = {"name": r["name"], "q_ratio": q}
            if durda is not None:
                run, qd = durda_match(q, r["v_imp"], r["phi"], durda, law=law)
                sfd = run.sfd
                ax.step(sfd.diameter / d_scale / 1e3, sfd.number, where="post", color=c, lw=0.8, ls="--",
                        label=f"{run.name}, Q/Q*_D = {qd:.2g}")
                match.update(durda=run.name, durda_q_ratio=qd)
            matches.append(match)
        log_axes(ax)
        ax.set_ylabel("N(>D)")
        ax.set_title(f"d_proj = {d / 1e3:.3g} km", fontsize=8)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=6, loc="upper right")
    axes[-1, 0].set_xlabel("D [km]")
    note = f"\ndashed: Durda et al. (2007) runs at the nearest Q/Q*_D, D / {d_scale:g}" if durda is not None else ""
    fig.suptitle(f"{Path(directory).name}: phi = {phi:g} deg (breakups {breakups.__version__}){note}", fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    return matches
