"""Parametric relations for the outcome of a collision: largest remnant, largest fragment,
slope q and constant c of the fragment SFD, as vectorised functions of the scaled impact
energy x and the impact speed v_imp [m/s].

Pick one by name (``get("sevecek2017")``), list them (``available()``) or add your own::

    class MyRelation(Relation):
        name = "mine"
        abscissa = "Q/Q*_D"
        def largest_remnant(self, x, v_imp): ...
        def largest_fragment(self, x, v_imp): ...
        def slope(self, x, v_imp): ...
        def constant(self, x, v_imp): ...

    register("mine", MyRelation)      # a class or factory (called with get's keyword options)
    register("mine-fixed", MyRelation())  # or an instance

Mass fractions are of M_tot = M_target + m_projectile. ``slope`` is the cumulative slope q of
log N(>D) = q log[D]_km + c (Eq. 15), negative.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from fits.units import to_si

_POLICIES = ("clip", "extrapolate", "raise")


def _x_and_v(x, v_imp):
    x = np.asarray(to_si(x, "", "x"), dtype=np.float64)
    v = np.asarray(to_si(v_imp, "m/s", "v_imp"), dtype=np.float64)
    if not np.all(np.isfinite(x)) or np.any(x < 0):
        raise ValueError("x (the scaled impact energy Q/Q*_D or Q_eff/Q*_D) must be finite and >= 0")
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ValueError("v_imp must be finite and > 0 m/s")
    return np.broadcast_arrays(x, v)


def _out(a):
    a = np.asarray(a, dtype=np.float64)
    return float(a) if a.ndim == 0 else a


class Relation:
    """Interface of a parametric relation. Subclasses implement the four methods.

    Attributes: ``name``; ``abscissa``, the energy the relation takes as x ("Q_eff/Q*_D" or
    "Q/Q*_D"); ``calibrated_x`` and ``calibrated_v`` [m/s], the ranges the relation was fitted on.
    """

    name = "relation"
    abscissa = "Q/Q*_D"
    calibrated_x = (0.0, np.inf)
    calibrated_v = (0.0, np.inf)
    has_constant = True

    def largest_remnant(self, x, v_imp):  # pragma: no cover - interface
        raise NotImplementedError

    def largest_fragment(self, x, v_imp):  # pragma: no cover - interface
        raise NotImplementedError

    def slope(self, x, v_imp):  # pragma: no cover - interface
        raise NotImplementedError

    def constant(self, x, v_imp):  # pragma: no cover - interface
        raise NotImplementedError

    def has_largest_remnant(self, x, v_imp):
        """True where a largest remnant distinct from the largest fragment exists (M_lr > M_lf)."""
        return np.asarray(self.largest_remnant(x, v_imp)) > np.asarray(self.largest_fragment(x, v_imp))

    def in_calibrated_range(self, x, v_imp):
        """True where (x, v_imp) lies inside the ranges the relation was calibrated on."""
        x, v = _x_and_v(x, v_imp)
        (x0, x1), (v0, v1) = self.calibrated_x, self.calibrated_v
        return (x >= x0) & (x <= x1) & (v >= v0) & (v <= v1)

    def sample(self, rng):
        """A copy with uncertain coefficients drawn from their stated ranges (none here)."""
        return self


# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sevecek2017Coefficients:
    """Coefficients of Eqs. (21), (23), (24) of Sevecek et al. (2017) that carry uncertainties.

    Names follow their place in the equations; ``RANGES`` gives each one's (low, high) as
    stated in the paper (e.g. 1_{-0.1}^{+0.2} in Eq. 21 is (0.9, 1.2)).
    """

    q_v: float = 1.0        # Eq. (21): (11.5 - q_v v) in the numerator
    q_x: float = 0.1        # Eq. (21): 1 + q_x x^-0.4 in the denominator
    lr_a: float = 0.6       # Eq. (23): [lr_a + 56 exp(-lr_b v)]
    lr_b: float = 1.0       # Eq. (23)
    lf_a: float = 0.24      # Eq. (24): lf_a v^3 x^(...)
    lf_b: float = 0.3       # Eq. (24): exp(-lf_b v) x
    lf_c: float = 11.0      # Eq. (24): + lf_c + 2 v


SEVECEK2017_RANGES = {
    "q_v": (0.9, 1.2), "q_x": (0.08, 0.11),
    "lr_a": (0.4, 1.1), "lr_b": (0.8, 1.6),
    "lf_a": (0.09, 0.84), "lf_b": (0.1, 0.5), "lf_c": (3.0, 26.0),
}


class Sevecek2017(Relation):
    """The relations of Sevecek et al. (2017), Eqs. (21)-(24), for D_pb = 10 km basalt targets.

    x = Q_eff/Q*_D (Eq. 20, Q*_D of Benz & Asphaug 1999); v_imp in m/s (km/s inside the
    formulas). Calibrated on v = 3-7 km/s and x of about 0.01-20 (the paper's grid).

    Behaviour outside the calibration, explicit and selectable:

    * ``v_policy`` (default "clip"): speeds outside 3-7 km/s are clamped to the nearest end
      ("clip"), used as they are ("extrapolate"), or rejected with ValueError ("raise").
      The v-terms (v^3, exp(-v)) change fast, so extrapolation is not the default; extrapolated,
      the (1.3 - 0.1 v) term of Eq. (22) changes sign above 13 km/s.
    * ``x_policy`` (default "extrapolate"): the formulas have sane limits, used as they are:
      x -> 0 gives M_lr -> 1, M_lf -> 0, q -> -12.3 + 0.75 v; x -> inf gives M_lr -> 0 and
      M_lf -> 0 (Eq. 24 falls as 1/x). "clip" clamps x to [0.01, 20]; "raise" rejects it.
    * ``largest_fragment`` is limited to min(Eq. 24, 1 - M_lr), so M_lr + M_lf <= 1 always.
    * Where Eq. (24) exceeds Eq. (23) (supercatastrophic impacts: x above about 2.6 at 3 km/s,
      24 at 5 km/s, 120 at 7 km/s) the paper's runs have no largest remnant distinct from the fragments
      and Eq. (23), fitted only where one exists, is an extrapolation: ``has_largest_remnant``
      is False there and the largest body is the largest fragment. Both values are returned
      as the formulas give them; a consumer decides (``collisional`` treats the M_lr body as
      one more fragment of the tail there).
    * ``constant`` (Eq. 22) is log10 N(>1 km) for D_pb = 10 km targets only. It is linear in x
      as printed in the paper, so it grows without bound (c = 22 at x = 20, 3 km/s, which no
      10 km target can supply); the paper notes c matters little because a model normalises
      the SFD to the mass budget anyway. Use it inside the calibrated range only.
    """

    name = "sevecek2017"
    abscissa = "Q_eff/Q*_D"
    calibrated_x = (0.01, 20.0)
    calibrated_v = (3e3, 7e3)

    def __init__(self, coefficients: Sevecek2017Coefficients | None = None, *,
                 v_policy: str = "clip", x_policy: str = "extrapolate"):
        for label, policy in (("v_policy", v_policy), ("x_policy", x_policy)):
            if policy not in _POLICIES:
                raise ValueError(f"{label} must be one of {_POLICIES}, got {policy!r}")
        self.coefficients = coefficients or Sevecek2017Coefficients()
        self.v_policy = v_policy
        self.x_policy = x_policy

    def __repr__(self) -> str:
        return f"Sevecek2017({self.coefficients}, v_policy={self.v_policy!r}, x_policy={self.x_policy!r})"

    def _prepare(self, x, v_imp):
        x, v = _x_and_v(x, v_imp)
        for label, arr, (lo, hi), policy, unit in (
            ("v_imp", v, self.calibrated_v, self.v_policy, "m/s"),
            ("x", x, self.calibrated_x, self.x_policy, ""),
        ):
            outside = (arr < lo) | (arr > hi)
            if policy == "raise" and np.any(outside):
                raise ValueError(f"{label} outside the calibrated range [{lo:g}, {hi:g}] {unit} of {self.name} "
                                 f"(set {label.split('_')[0]}_policy='clip' or 'extrapolate' to allow it)")
        if self.v_policy == "clip":
            v = np.clip(v, *self.calibrated_v)
        if self.x_policy == "clip":
            x = np.clip(x, *self.calibrated_x)
        return x, v / 1e3

    def slope(self, x, v_imp):
        """Cumulative SFD slope q, Eq. (21)."""
        x, v = self._prepare(x, v_imp)
        k = self.coefficients
        with np.errstate(divide="ignore", over="ignore"):
            denom = 1.0 + k.q_x * np.power(x, -0.4)  # inf at x = 0: the fraction -> 0
            q = -12.3 + 0.75 * v + (11.5 - k.q_v * v) * np.exp(-5e-3 * x) / denom
        return _out(q)

    def constant(self, x, v_imp):
        """Constant c of Eq. (15), log10 N(>1 km) for a 10 km target, Eq. (22)."""
        x, v = self._prepare(x, v_imp)
        return _out(0.9 + 2.3 * np.exp(-0.35 * v) + (1.3 - 0.1 * v) * x)

    def _lr(self, x, v):
        k = self.coefficients
        return 1.0 / (1.0 + (k.lr_a + 56.0 * np.exp(-k.lr_b * v)) * np.power(x, 0.8 + 8.0 * np.exp(-0.7 * v)))

    def largest_remnant(self, x, v_imp):
        """M_lr / M_tot, Eq. (23)."""
        x, v = self._prepare(x, v_imp)
        return _out(self._lr(x, v))

    def largest_fragment(self, x, v_imp):
        """M_lf / M_tot, Eq. (24), limited to 1 - M_lr (see the class notes)."""
        x, v = self._prepare(x, v_imp)
        k = self.coefficients
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            t1 = k.lf_a * v**3 * np.power(x, -0.6 - 2.0 * np.exp(-0.3 * v))  # inf at x = 0
            lf = 1.0 / (t1 + np.exp(-k.lf_b * v) * x + k.lf_c + 2.0 * v)
        lr = self._lr(x, v)
        return _out(np.minimum(lf, 1.0 - lr))

    def sample(self, rng):
        """A copy whose uncertain coefficients are drawn within the paper's ranges.

        The paper states asymmetric scatter ranges (e.g. 0.24_{-0.15}^{+0.60}), not Gaussian
        errors. Each coefficient is drawn independently from a two-piece uniform distribution
        with the nominal value as its median: with probability 1/2 uniformly in
        [low, nominal], otherwise in [nominal, high] (:data:`SEVECEK2017_RANGES`). A plain
        uniform draw over [low, high] would move the median of skewed coefficients away from the
        paper's fit (e.g. lf_a to 0.465) and bias a Monte-Carlo ensemble.
        """
        drawn = {}
        for f in fields(Sevecek2017Coefficients):
            lo, hi = SEVECEK2017_RANGES[f.name]
            nominal = getattr(Sevecek2017Coefficients(), f.name)
            drawn[f.name] = float(rng.uniform(lo, nominal) if rng.random() < 0.5 else rng.uniform(nominal, hi))
        return Sevecek2017(replace(self.coefficients, **drawn), v_policy=self.v_policy, x_policy=self.x_policy)


# --------------------------------------------------------------------------------------------
class Morbidelli2009(Relation):
    """The relations of Morbidelli et al. (2009, Icarus 204, 558), x = Q/Q*_D, independent of v.

    M_lr/M_tot = -0.5 (x - 1) + 0.5 for x < 1 and -0.35 (x - 1) + 0.5 for x > 1;
    M_lf/M_tot = 8e-3 x exp(-(x/4)^2); q = -10 + 7 x^0.4 exp(-x/7).

    Explicit behaviour where the forms break: the linear M_lr reaches 0 at x = 1 + 0.5/0.35
    (about 2.43); beyond it M_lr is 0 (no largest remnant; ``has_largest_remnant`` is False).
    M_lf is limited to 1 - M_lr. The relation defines no SFD constant: the tail is normalised
    to the mass budget, so ``constant`` raises NotImplementedError (``has_constant`` is False).
    Derived from SPH runs of 100 km targets (Durda et al. 2007); x outside about 0.01-20 is an
    extrapolation (used as it is).
    """

    name = "morbidelli2009"
    abscissa = "Q/Q*_D"
    calibrated_x = (0.01, 20.0)
    has_constant = False

    def largest_remnant(self, x, v_imp):
        x, _ = _x_and_v(x, v_imp)
        lr = np.where(x < 1.0, -0.5 * (x - 1.0) + 0.5, -0.35 * (x - 1.0) + 0.5)
        return _out(np.clip(lr, 0.0, 1.0))

    def largest_fragment(self, x, v_imp):
        x, _ = _x_and_v(x, v_imp)
        lf = 8e-3 * x * np.exp(-((x / 4.0) ** 2))
        return _out(np.minimum(lf, 1.0 - np.asarray(self.largest_remnant(x, v_imp))))

    def slope(self, x, v_imp):
        x, _ = _x_and_v(x, v_imp)
        return _out(-10.0 + 7.0 * np.power(x, 0.4) * np.exp(-x / 7.0))

    def constant(self, x, v_imp):
        raise NotImplementedError("morbidelli2009 defines no SFD constant c: normalise the fragment "
                                  "tail to the mass budget instead")


class Vernazza2018(Morbidelli2009):
    """Morbidelli et al. (2009) with the largest fragment of Vernazza et al. (2018, A&A 618,
    A154), Appendix A: M_lf/M_tot = 8e-3 x^1.4 exp(-(x/3)^1.6) (limited to 1 - M_lr); M_lr and
    q as :class:`Morbidelli2009`. This is what the Boulder code (github.com/miroslavbroz/boulder
    6162461, ``ucrm_ejecta_mass.f``) uses for targets above 100 km. Below x = 1 its M_lf is
    smaller than Morbidelli et al.'s (0.4 times at x = 0.1).
    """

    name = "vernazza2018"

    def largest_fragment(self, x, v_imp):
        x, _ = _x_and_v(x, v_imp)
        lf = 8e-3 * np.power(x, 1.4) * np.exp(-np.power(x / 3.0, 1.6))
        return _out(np.minimum(lf, 1.0 - np.asarray(self.largest_remnant(x, v_imp))))


# --------------------------------------------------------------------------------------------
_REGISTRY: dict[str, object] = {"sevecek2017": Sevecek2017, "morbidelli2009": Morbidelli2009,
                                "vernazza2018": Vernazza2018}
_METHODS = ("largest_remnant", "largest_fragment", "slope", "constant")


def register(name: str, relation, *, overwrite: bool = False) -> None:
    """Register ``relation`` (an instance, or a class/factory called with ``get``'s options) as ``name``."""
    if not isinstance(name, str) or not name:
        raise ValueError("name must be a non-empty string")
    if name in _REGISTRY and not overwrite:
        raise ValueError(f"a relation named {name!r} is already registered (pass overwrite=True to replace it)")
    if not callable(relation) or isinstance(relation, Relation):
        missing = [m for m in _METHODS if not callable(getattr(relation, m, None))]
        if missing:
            raise ValueError(f"relation {name!r} lacks the method(s) {missing}")
    _REGISTRY[name] = relation


def available() -> list[str]:
    """Names of the registered relations."""
    return sorted(_REGISTRY)


def _import_relation(spec: str) -> None:
    """Import ``package.module:Name`` and register that relation under ``spec``."""
    import importlib

    module_name, _, attr = spec.partition(":")
    try:
        obj = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"cannot import relation {spec!r}: {exc}") from None
    register(spec, obj)


#: "derived:PATH" -> SHA-1 of PATH's bytes when its relation was fitted: a summary.csv that has
#: changed since (a sweep went on) is fitted again
_DERIVED: dict[str, bytes] = {}


def _stamp(name: str) -> bytes | None:
    import hashlib

    try:
        return hashlib.sha1(Path(name[len("derived:"):]).read_bytes()).digest()
    except OSError:
        return None


def _derived(name, relation, **policies) -> Sevecek2017:
    rel = Sevecek2017(relation.coefficients, **policies)
    rel.name = name
    return rel


def get(name, **options):
    """The relation registered as ``name`` (a relation object is returned as it is).

    ``name`` may also be ``"package.module:Name"``: the class, factory or instance ``Name`` is
    imported and registered under that name (this is how a command line picks a user's relation),
    or ``"derived:DIR/summary.csv"``: Eqs. (21)-(24) refitted to a sweep's runs
    (:func:`fits.derive.derive_from_summary`), registered under that name and fitted again when
    the file has changed since.

    Keyword ``options`` go to the relation's constructor (e.g. ``v_policy`` of sevecek2017).
    """
    if not isinstance(name, str):
        missing = [m for m in _METHODS if not callable(getattr(name, m, None))]
        if missing:
            raise ValueError(f"{name!r} is not a relation: it lacks {missing}")
        return name
    stamp = _stamp(name) if name.startswith("derived:") else None
    if name.startswith("derived:") and (name not in _REGISTRY or _DERIVED.get(name) != stamp):
        from fits.derive import derive_from_summary  # fits.derive imports this module

        relation = derive_from_summary(name[len("derived:"):]).relation
        register(name, functools.partial(_derived, name, relation), overwrite=True)
        _DERIVED[name] = stamp
    elif name not in _REGISTRY and ":" in name:
        _import_relation(name)
    try:
        entry = _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown relation {name!r}; available: {', '.join(available())} "
                         "(or 'package.module:Name' to import one)") from None
    if isinstance(entry, type) or (callable(entry) and not all(callable(getattr(entry, m, None)) for m in _METHODS)):
        return entry(**options)
    if options:
        raise ValueError(f"relation {name!r} is a registered instance and takes no options, got {sorted(options)}")
    return entry
