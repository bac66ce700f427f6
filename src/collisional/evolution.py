"""The time loop of the Monte-Carlo collisional model (after the Boulder code, Morbidelli et
al. 2009 and its supplement).

Per step of length dt, for every target bin k of population t and projectile bin l of
population p (each physical pair counted once: the projectile is the smaller bin, ties across
populations go to the later population; within one bin of one population there are N(N-1)/2
pairs):

* expected collisions  n_kl = P_pt N_k N_l (D_k + D_l)^2 / 4 dt  (P the intrinsic collision
  probability, D the diameters of the bins' mean bodies), turned into an integer by stochastic
  rounding (floor, plus one with probability equal to the fractional part; the Boulder
  convention) or by a Poisson draw, all from one seeded :class:`numpy.random.Generator`;
* each collision removes the projectile and, unless its largest remnant stays in the target's
  bin (cratering), the target, and adds the outcome of :mod:`collisional.outcomes` (largest
  remnant, largest fragment, power-law tail) to the target population's bins; mass below the
  smallest bin is booked as lost. A remnant that stays erodes its bin (net mass m_p - M_ej);
  the share of such events that carries the body across the bin's lower edge is drawn with
  the same rounding from a sub-bin reconstruction of the SFD (see :func:`_step_rates`);
* the outcome of one collision of a pair of bins is that of the bins' nominal bodies: Q,
  Q*_D, the relation and the fragment distribution do not change in time, so they are
  computed once per run (:meth:`Engine.outcomes`, :func:`_pair_static`) and a step only draws
  the numbers of collisions and sums their outcomes (:func:`_apply`; the pure power-law parts
  of the tails of all collisions are summed per exponent and expanded into bins once). The
  difference between the bins' current mean bodies and the nominal ones goes to the largest
  remnant (or fragment), so the mass budget stays exact;
* projectiles come also from a small-size tail below the smallest bin, re-extrapolated every
  step from the smallest decade of bins (:class:`TailSpec`; Morbidelli et al. 2009 supplement),
  against truncation waves (Marzari et al. 1995). The tail's bodies are not tracked: their mass
  is booked as coming in; collisions with tail projectiles that would add mass to the tracked
  bins are skipped (the Boulder code's rule);
* dynamical removal: each bin loses N (1 - exp(-dt/tau(D))) bodies (and a population-decay
  fraction), with the same rounding; a transport matrix may move them to another population.

Step control (the Boulder code's, made explicit): a step is redone with half the length, and
fresh draws, if a bin would be left with negative bodies or mass, or if a bin loses more than
``max_loss_fraction`` of its bodies or mass net of its gains in the step (judged only in bins
where at least ``min_events`` bodies are expected to leave, so that one stochastic event in a
bin of few bodies is not taken for a step-size error), or more than that fraction of its mass
to cratering erosion. The next step grows by ``dt_growth`` or shrinks towards
``target_loss_fraction``, and the share of a bin's bodies that erosion carries across its edge
is kept below ``max_courant`` (the upwind flux's stability limit is 1). The tracked mass is
checked every step against the booked flows (relative 1e-9, else the run stops with a
diagnosis). The run is reproducible from its seed, for any number of threads.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from collisional.bins import Grid, sphere_diameter
from collisional.boulder import DecayTable
from collisional.outcomes import (DEFAULT_SMALL_SLOPE, INTEGER_BELOW, Q_RANGE, TABLE_COLUMNS, TAIL_NORMALISATIONS,
                                  TAIL_TURNOVERS, _bin_of_mass, _edge_turnover, _expand_amplitudes, _pack_tables,
                                  _tail_buffers, _lr_stays, _mass_above, _place_tail, _remnant, _tail_shape,
                                  _tail_tables, edge_powers, tail_c_max, tail_edge_turnover)

YEAR = 365.25 * 86400.0


# --------------------------------------------------------------------------------------------
@dataclass
class TailSpec:
    """Small-size tail below the smallest bin (Morbidelli et al. 2009 supplement; Boulder code).

    The tail's bins are ``mass_ratio`` apart in mass (Boulder: 2) and reach down to the mass of
    the smallest projectile that could disrupt a body of the smallest bin at Q*_D = ``q_star``,
    divided by ``safety`` (Boulder: Q* = 1e5 erg/g = 10 J/kg and a factor 40):
    m_min = 2 q_star m_0 / (v^2 safety), v the population's own impact speed. ``q_star`` None:
    the population's Q*_D at the smallest bin. Its cumulative slope is that of the bins between
    the smallest bin and ``fit_decades`` decades of diameter above it (Boulder: bin 1 to bin 23),
    by least squares over the bins of that window (-2.5 when fewer than three are occupied),
    limited to ``slope_range``; it is normalised to the fitted line at the smallest bin.
    ``skip_mass_adding``: skip collisions with tail projectiles that would put more mass into
    the bins than the target brought (the Boulder code's rule; the tail is extrapolated, not
    evolved). Tail projectiles' mass is booked as ``from_tail`` either way.
    """

    enabled: bool = True
    mass_ratio: float = 2.0
    q_star: float | None = None
    safety: float = 40.0
    fit_decades: float = 1.0
    max_bins: int = 60
    slope_range: tuple = (-4.0, -1.0)
    skip_mass_adding: bool = True

    def validate(self):
        if not (1.0 < self.mass_ratio <= 100.0):
            raise ValueError(f"tail.mass_ratio must be in (1, 100], got {self.mass_ratio!r}")
        if self.q_star is not None and not (self.q_star > 0):
            raise ValueError(f"tail.q_star must be > 0 J/kg, got {self.q_star!r}")
        if not (self.safety >= 1.0):
            raise ValueError(f"tail.safety must be >= 1, got {self.safety!r}")
        if not (0.1 <= self.fit_decades <= 5.0):
            raise ValueError(f"tail.fit_decades must be in [0.1, 5], got {self.fit_decades!r}")
        if not (0 <= int(self.max_bins) <= 200):
            raise ValueError(f"tail.max_bins must be in [0, 200], got {self.max_bins!r}")
        lo, hi = self.slope_range
        if not (-10.0 <= lo < hi < 0.0):
            raise ValueError(f"tail.slope_range must satisfy -10 <= low < high < 0, got {self.slope_range!r}")


@dataclass
class Numerics:
    """Time stepping. Times in seconds."""

    dt_max: float = 1e7 * YEAR
    dt_initial: float = 1.0 * YEAR
    dt_min: float = 1e-3 * YEAR
    dt_growth: float = 2.0
    max_loss_fraction: float = 0.2
    target_loss_fraction: float | None = None   # default: half of max_loss_fraction
    min_events: float = 10.0
    max_courant: float = 0.5
    rounding: str = "stochastic"
    max_steps: int = 10_000_000
    threads: int = 1            # numba threads for the fragment pass; 0: numba's default (all cores)

    def validate(self):
        for name in ("dt_max", "dt_initial", "dt_min"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"numerics.{name} must be finite and > 0 s, got {v!r}")
        if self.dt_min > self.dt_max:
            raise ValueError(f"numerics.dt_min must be <= numerics.dt_max = {self.dt_max / YEAR:g} yr, "
                             f"got {self.dt_min / YEAR:g} yr")
        if not (1.0 <= self.dt_growth <= 10.0):
            raise ValueError(f"numerics.dt_growth must be in [1, 10], got {self.dt_growth!r}")
        if not (0.0 < self.max_loss_fraction < 1.0):
            raise ValueError(f"numerics.max_loss_fraction must be in (0, 1), got {self.max_loss_fraction!r}")
        t = self.target_loss
        if not (0.0 < t <= self.max_loss_fraction):
            raise ValueError(f"numerics.target_loss_fraction must be in (0, max_loss_fraction], got {t!r}")
        if self.rounding not in ("stochastic", "poisson"):
            raise ValueError(f"numerics.rounding must be 'stochastic' or 'poisson', got {self.rounding!r}")
        if not (0.0 < self.max_courant <= 1.0):
            raise ValueError(f"numerics.max_courant must be in (0, 1], got {self.max_courant!r}")
        if not (isinstance(self.threads, int) and self.threads >= 0):
            raise ValueError(f"numerics.threads must be an integer >= 0, got {self.threads!r}")
        if not (self.min_events >= 0):
            raise ValueError(f"numerics.min_events must be >= 0, got {self.min_events!r}")
        if not (isinstance(self.max_steps, int) and self.max_steps >= 1):
            raise ValueError(f"numerics.max_steps must be an integer >= 1, got {self.max_steps!r}")

    @property
    def target_loss(self) -> float:
        return 0.5 * self.max_loss_fraction if self.target_loss_fraction is None else self.target_loss_fraction


@dataclass
class ModelSpec:
    """Everything one run needs (SI units). ``p_i[i, j]``, ``v_imp[i, j]``: projectiles of
    population i on targets of population j [m^-2 s^-1, m/s]. ``transport[i, j]``: fraction of
    bodies dynamically removed from i that join j (None: all leave)."""

    grid: Grid
    populations: list
    p_i: np.ndarray
    v_imp: np.ndarray
    fragmentation: object
    t_end: float
    output_times: np.ndarray
    t_start: float = 0.0
    numerics: Numerics = field(default_factory=Numerics)
    tail: TailSpec = field(default_factory=TailSpec)
    transport: np.ndarray | None = None
    small_slope: float = DEFAULT_SMALL_SLOPE
    tail_normalisation: str = "mass"
    tail_turnover: str = "exact"
    integer_below: float = INTEGER_BELOW
    tabulate_relation: bool = True
    sample_relation: bool = False
    breakup_d_min: float = 100e3
    breakup_max_lr: float = 1.0

    def validate(self):
        n = len(self.populations)
        if n == 0:
            raise ValueError("a run needs at least one population")
        names = [p.name for p in self.populations]
        if len(set(names)) != n:
            raise ValueError(f"population names must be unique, got {names}")
        for p in self.populations:
            if p.number.size != self.grid.n:
                raise ValueError(f"population {p.name!r} has {p.number.size} bins, the grid {self.grid.n}")
        self.p_i = np.asarray(self.p_i, dtype=np.float64).reshape(n, n)
        self.v_imp = np.asarray(self.v_imp, dtype=np.float64).reshape(n, n)
        if np.any(self.p_i < 0) or not np.all(np.isfinite(self.p_i)):
            raise ValueError("collisions.p_i must be finite and >= 0 (0 switches a pair off)")
        if np.any((self.p_i > 0) & ~(self.v_imp > 0)):
            raise ValueError("every pair of populations that collides needs an impact speed v_imp > 0")
        if self.transport is not None:
            self.transport = np.asarray(self.transport, dtype=np.float64).reshape(n, n)
            if np.any(self.transport < 0) or np.any(self.transport.sum(axis=1) > 1 + 1e-12):
                raise ValueError("transport fractions must be >= 0 and sum to <= 1 per source population")
        if not (self.t_end > self.t_start):
            raise ValueError(f"t_end must be > t_start, got {self.t_end!r} <= {self.t_start!r}")
        out = np.unique(np.asarray(self.output_times, dtype=np.float64))
        out = out[(out > self.t_start) & (out <= self.t_end)]
        self.output_times = np.union1d(out, [self.t_end])
        if not (-3.0 < self.small_slope < 0.0):
            raise ValueError(f"fragments.small_slope must be in (-3, 0), got {self.small_slope!r}")
        if self.tail_normalisation not in TAIL_NORMALISATIONS:
            raise ValueError(f"fragments.tail_normalisation must be one of {TAIL_NORMALISATIONS}, "
                             f"got {self.tail_normalisation!r}")
        if self.tail_turnover not in TAIL_TURNOVERS:
            raise ValueError(f"fragments.tail_turnover must be one of {TAIL_TURNOVERS}, got {self.tail_turnover!r}")
        if not (0.0 < self.breakup_max_lr <= 1.0):
            raise ValueError(f"breakups.max_lr_fraction must be in (0, 1], got {self.breakup_max_lr!r}")
        self.numerics.validate()
        self.tail.validate()


# --------------------------------------------------------------------------------------------
@njit(cache=True)
def _edge_fraction(d, s, L, den):
    """Fraction of a bin's bodies within d (in ln m) of the edge where mu = 0, for a density
    exp(s mu) over mu in [0, L] (``den`` = expm1(s L)): expm1(s d)/expm1(s L); d/L for s = 0;
    at most 1."""
    if d >= L:
        return 1.0
    if abs(s * L) < 1e-8:
        return d / L
    return np.expm1(s * d) / den


@njit(cache=True)
def _lookup(x, Dp, Dt, valid, tp, K, spd, w, tab, eff, lx0, dlx, lr0, dlr, overlap, qmin, qmax,
            out_flr, out_flf, out_q):
    """(f_lr, f_lf, q) of every pair from the relation tables (ln(1 - f_lr), ln f_lf and q linear
    in log10 x), the blend weight of the target bin, and the Q_eff overlap fraction for
    components on Q_eff."""
    nx = tab.shape[3]
    no = overlap.size
    for i in range(x.size):
        if not valid[i]:
            out_flr[i] = 1.0
            out_flf[i] = 0.0
            out_q[i] = -2.5
            continue
        w1 = w[tp[i], K[i]] if tab.shape[0] > 1 else 0.0
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        for c in range(tab.shape[0]):
            wc = (1.0 - w1) if c == 0 else w1
            if wc <= 0.0:
                continue
            xr = x[i]
            if eff[c]:
                f = (np.log10(Dp[i] / Dt[i]) - lr0) / dlr
                if f <= 0.0:
                    xr *= overlap[0]
                elif f >= no - 1:
                    xr *= overlap[no - 1]
                else:
                    j = int(f)
                    xr *= overlap[j] + (overlap[j + 1] - overlap[j]) * (f - j)
            f = (np.log10(max(xr, 1e-300)) - lx0) / dlx
            if f < 0.0:
                f = 0.0
            elif f > nx - 1.000001:
                f = nx - 1.000001
            j = int(f)
            u = f - j
            s = spd[i]
            a0 += wc * np.exp(tab[c, s, 0, j] * (1.0 - u) + tab[c, s, 0, j + 1] * u)   # ejected fraction
            a1 += wc * np.exp(tab[c, s, 1, j] * (1.0 - u) + tab[c, s, 1, j + 1] * u)
            a2 += wc * (tab[c, s, 2, j] * (1.0 - u) + tab[c, s, 2, j + 1] * u)
        out_flr[i] = 1.0 - min(a0, 1.0)
        out_flf[i] = a1
        out_q[i] = min(max(a2, qmin), qmax)


@njit(cache=True)
def _pair_static(tp, K, G, Mt, mp, flr, flf, q, q2, medges, integer_below, c_max, edge_turnover, skip_adding, fill, offsets,
                 keep, stays, Mlr_o, Mlf_o, Mej_o, lr_bin, lf_bin, head_below, dlog,
                 jlo_o, ja_o, C_o, tot_o, Kn_o, Km_o, qa_o, tab):
    """The outcome of one collision of every pair, fixed for the run (nominal masses): whether
    the target leaves its bin (its largest remnant lands in another bin, or there is none), the
    remnant, the largest fragment and their bins, the mass per event of fragments that go below
    the grid outside the tail walk (``head_below``: not the remnant; with the ejecta a tail capped at
    ``c_max`` cannot hold, see :func:`collisional.outcomes._tail_shape`), the cratering mass loss of a remnant that stays, ln(1 + (m_p -
    M_ej)/M_t) (the shift of a staying remnant, for the edge-crossing fraction ``phi`` of
    :func:`_step_rates`), and the tail tables of :func:`collisional.outcomes._tail_tables`.

    ``fill`` False: only the table lengths (``offsets[i + 1] - offsets[i]``) are computed;
    True: the tables are written at ``offsets``. The fragment slopes q are rounded to multiples
    of ``PURE_Q_STEP``, so that the pairs whose tails are one power law N ~ D^q down to the
    grid's end (``qa_o`` = q; q2 for the rest) share the power laws :func:`_apply` sums at once.

    Collisions with tail projectiles (G < 0) that would put more mass into the tracked bins
    (remnant, largest fragment, fragments above the smallest bin's lower edge, continuous
    distribution) than the target brought are switched off (``keep`` False), the Boulder
    code's rule: the extrapolated tail must not feed mass into the model.
    """
    scc, scp, sfn, sfp, sdn, sdm, sfd = _tail_buffers(medges.shape[1])
    for i in range(tp.size):
        t, k = tp[i], K[i]
        me = medges[t]
        Mlr, Mlf, Mej = _remnant(Mt[i], mp[i], flr[i], flf[i])
        st = _lr_stays(Mlr, Mt[i], me, k)
        stays[i] = st
        Mlr_o[i], Mlf_o[i], Mej_o[i] = Mlr, Mlf, Mej
        dlog[i] = np.log1p((mp[i] - Mej) / Mt[i]) if st else 0.0
        keep[i] = True
        if skip_adding and G[i] < 0:
            placed = Mlr if Mlr >= me[0] else 0.0
            if Mlf >= me[0]:
                placed += Mlf
                rest = Mej - Mlf
                if rest > 0.0:
                    C, w, ut, qq, _ = _tail_shape(rest / Mlf, q[i], q2, c_max)
                    if edge_turnover:
                        lfb0 = _bin_of_mass(Mlf, me, -1)
                        if lfb0 >= 0:
                            w, ut, _ = _edge_turnover(rest / Mlf, C, w, ut, qq, q2, np.cbrt(me[lfb0] / Mlf),
                                                      np.cbrt(me[1] / me[0]))
                    placed += Mlf * _mass_above(np.cbrt(me[0] / Mlf), C, qq, q2, w, ut)
            if placed > Mt[i]:
                keep[i] = False
        hb = 0.0
        lrb = -2
        if Mlr > 0.0:
            lrb = k if st else _bin_of_mass(Mlr, me, k)
        lr_bin[i] = lrb
        Mrest = max(Mej - Mlf, 0.0)
        lfb = -1
        jlo_o[i] = 0
        ja_o[i] = -1
        qa_o[i] = q2
        if Mlf <= 0.0:
            hb += Mrest
        else:
            lfb = _bin_of_mass(Mlf, me, -1)
            if lfb < 0:
                hb += Mlf + Mrest
        lf_bin[i] = lfb
        head_below[i] = hb
        length = 0
        if lfb >= 0 and Mrest > 0.0:
            qi = np.round(q[i] / PURE_Q_STEP) * PURE_Q_STEP
            jlo, ja, C, tot, Kn, Km, qa, lost = _tail_tables(Mlf, Mrest, qi, q2, me, lfb, integer_below, c_max,
                                                             edge_turnover,
                                                             scc, scp, sfn, sfp, sdn, sdm, sfd)
            jlo_o[i], ja_o[i], C_o[i], tot_o[i], Kn_o[i], Km_o[i], qa_o[i] = jlo, ja, C, tot, Kn, Km, qa
            if lost > 0.0:
                head_below[i] += lost * Mlf
            length = lfb - jlo + 1
            if fill:
                _pack_tables(scc, scp, sfn, sfp, sdn, sdm, sfd, length, tab, offsets[i])
        if not fill:
            offsets[i + 1] = length


@njit(cache=True)
def _subbin_slopes(N, ln_ratio):
    """Local slope d ln N_bin / d ln m of every bin from its neighbours' counts (central;
    one-sided at the ends and next to empty bins; 0 where undetermined), limited to [-3, 3];
    ``ln_ratio`` = ln(bin mass ratio)."""
    P, n = N.shape
    s = np.zeros((P, n))
    for p in range(P):
        for k in range(n):
            if N[p, k] <= 0.0:
                continue
            lk = np.log(N[p, k])
            down = k > 0 and N[p, k - 1] > 0.0
            up = k < n - 1 and N[p, k + 1] > 0.0
            if down and up:
                v = 0.5 * (np.log(N[p, k + 1]) - np.log(N[p, k - 1])) / ln_ratio
            elif down:
                v = (lk - np.log(N[p, k - 1])) / ln_ratio
            elif up:
                v = (np.log(N[p, k + 1]) - lk) / ln_ratio
            else:
                v = 0.0
            s[p, k] = min(max(v, -3.0), 3.0)
    return s


@njit(cache=True)
def _step_rates(blocks, sig, is_self, tp, pp, K, L, G, stays, dlog, N, Next, ln_ratio, lnr, rate, phi,
                leaving, crossing, craters, active):
    """Expected collisions per unit time of every pair, P N_k N_l (D_k + D_l)^2 / 4 (``sig``
    holds P (D_k + D_l)^2 / 4; N(N-1)/2 pairs within one bin; 0 unless a body is on each side),
    and for remnants that stay (cratering) the signed fraction ``phi`` of events whose remnant
    crosses a bin edge.

    Within a bin the bodies are taken as distributed like exp(s mu), mu = ln(m / lower edge) in
    [0, L], L = ln(bin mass ratio) (``lnr``), with s the local slope d ln N_bin / d ln m of the
    bin counts (:func:`_subbin_slopes`; a second-order, MUSCL-like reconstruction; s = 0 is
    log-uniform).
    A cratering event that shrinks its target by delta = ln(M_t/M_lr) then moves it across the
    lower edge with probability (exp(s delta) - 1)/(exp(s L) - 1) (phi < 0); accretion moves it
    across the upper edge likewise (phi > 0). This upwind flux replaces a drift of the bin's mean.

    Per bin (added to the arrays given): ``leaving``, the bodies per unit time that leave as
    targets whose remnant lands elsewhere or as projectiles; ``crossing``, the remnants that
    cross an edge; ``craters``, the cratering events whose remnant stays.

    The pairs come in blocks of one target bin (pairs ``blocks[b]`` ... ``blocks[b + 1] - 1``
    share target population and bin): a block whose target bin holds less than one body gets
    rate 0 without reading its pairs' records. The pairs with a non-zero rate are listed, in
    order, in ``active``; returns their number.
    """
    P, n = N.shape
    subslope = _subbin_slopes(N, ln_ratio)
    den_lo = np.empty((P, n))
    den_hi = np.empty((P, n))
    for t in range(P):
        for k in range(n):
            den_lo[t, k] = np.expm1(subslope[t, k] * lnr[t])
            den_hi[t, k] = np.expm1(-subslope[t, k] * lnr[t])
    na = 0
    for b in range(blocks.size - 1):
        s, e = blocks[b], blocks[b + 1]
        t, k = tp[s], K[s]
        Nt = N[t, k]
        if Nt < 1.0:
            rate[s:e] = 0.0
            phi[s:e] = 0.0
            continue
        for i in range(s, e):
            Np = Next[pp[i], L[i]]
            r = 0.0
            if Np >= 1.0 and (not is_self[i] or Nt >= 2.0):
                r = sig[i] * (0.5 * Nt * (Nt - 1.0) if is_self[i] else Nt * Np)
            rate[i] = r
            ph = 0.0
            if r > 0.0:
                active[na] = i
                na += 1
                if stays[i]:
                    d = dlog[i]
                    if d < 0.0:                                   # density at the lower edge
                        ph = -_edge_fraction(-d, subslope[t, k], lnr[t], den_lo[t, k])
                    elif d > 0.0:                                 # density at the upper edge
                        ph = _edge_fraction(d, -subslope[t, k], lnr[t], den_hi[t, k])
                    craters[t, k] += r
                    crossing[t, k] += r * abs(ph)
                else:
                    leaving[t, k] += r
                if G[i] >= 0:
                    leaving[pp[i], G[i]] += r
            phi[i] = ph
    return na


#: Fragment slopes q are rounded to multiples of this (see _pair_static).
PURE_Q_STEP = 0.01

#: Pairs are applied in this many chunks with private gain buffers, summed in a fixed order:
#: results do not depend on the number of threads.
APPLY_CHUNKS = 2


@njit(cache=True, parallel=True)
def _apply(idx, count, cross, phi, pf, pi, tab, medges, E, F, cls_pop, integer_below, mean, tail_mass, gain_n, gain_m,
           below, removed, tail_in, eroded):
    """Add the fragments of every realised collision to the target populations' bins (the
    per-pair outcomes of :func:`_pair_static`), remove targets that leave and projectiles from
    their bins (``removed``; tail projectiles' mass to ``tail_in``), move the ``cross`` remnants
    of cratering events that cross a bin edge, and book the erosion of staying remnants
    (``eroded``).

    The outcomes are those of the bins' nominal bodies (M_t, m_p); the bodies removed have the
    bins' current mean masses. The difference goes to the largest remnant (a target lighter
    than nominal leaves a lighter remnant, its fragments are those of the nominal body), or, if
    there is no remnant to take it (no remnant, or it would lose more than half its mass), to
    the largest fragment on the same terms, or else every mass the collision puts anywhere is
    scaled by (mean M_t + mean m_p)/(M_t + m_p). A
    remnant that stays in its bin changes the bin's mass by mean m_p - M_ej. The mass budget
    closes exactly; fragment groups keep their mean masses inside their bins.
    Per pair, ``pf`` holds (M_t, m_p, M_lr, M_lf, M_ej, head_below, C, tot, Kn, Km) and ``pi``
    (target and projectile population, K, L, G, lr_bin, lf_bin, jlo, ja, exponent class, stays,
    first table row, table rows) of :class:`PairTable`, one record per pair. The power-law parts
    of the tails are summed per exponent class (rows of ``E``, ``F``; class c belongs to
    population ``cls_pop[c]``) and expanded into bins once. Only the pairs listed in ``idx`` (in
    ascending order: those with ``count`` > 0) are read.
    """
    P, n = gain_n.shape
    ncl = E.shape[0]
    nch = APPLY_CHUNKS
    gn = np.zeros((nch, P, n))
    gm = np.zeros((nch, P, n))
    an = np.zeros((nch, ncl, n))
    am = np.zeros((nch, ncl, n))
    rm = np.zeros((nch, P, n))
    er = np.zeros((nch, P, n))
    bl = np.zeros((nch, P))
    ti = np.zeros((nch, P))
    for ch in prange(nch):
        lo = idx.size * ch // nch
        hi = idx.size * (ch + 1) // nch
        cur = -1
        me = medges[0]
        g_n, g_m, a_n, a_m = gn[ch, 0], gm[ch, 0], an[ch], am[ch]
        for ii in range(lo, hi):
            i = idx[ii]
            c = count[i]
            t, p, k, g = pi[i, 0], pi[i, 1], pi[i, 2], pi[i, 4]
            if t != cur:                   # pairs are ordered by target population
                cur = t
                me = medges[t]
                g_n, g_m = gn[ch, t], gm[ch, t]
            Mt, mp, Mlr, Mlf, Mej = pf[i, 0], pf[i, 1], pf[i, 2], pf[i, 3], pf[i, 4]
            lr, f = pi[i, 5], pi[i, 6]
            m_p = mean[p, g] if g >= 0 else tail_mass[p, pi[i, 3]]
            if g >= 0:
                rm[ch, p, g] += c
            else:
                ti[ch, p] += c * m_p
            st = pi[i, 10] != 0
            m_t = mean[t, k]
            wm = c                                  # mass weight of the fragments
            m_lf = Mlf
            if st:                                  # the remnant stays: the bin's mass changes
                g_m[k] += c * (m_p - Mej)
                er[ch, t, k] += c * max(Mej - m_p, 0.0)
            else:
                rm[ch, t, k] += c
                d = m_t + m_p - Mt - mp
                m_lr = Mlr + d
                if Mlr <= 0.0 or m_lr < 0.5 * Mlr:          # no remnant to take the difference:
                    m_lr = Mlr
                    if f >= 0 and Mlf + d >= 0.5 * Mlf:     # the largest fragment
                        m_lf = Mlf + d
                    else:                                   # or all, in proportion
                        wm = c * (m_t + m_p) / (Mt + mp)
                        m_lr = Mlr * wm / c
                        m_lf = Mlf * wm / c
                if lr >= 0:
                    g_n[lr] += c
                    g_m[lr] += c * m_lr
                elif lr == -1:
                    bl[ch, t] += c * m_lr
            b_ = wm * pf[i, 5]
            if f >= 0:
                g_n[f] += c
                g_m[f] += c * m_lf
                if pi[i, 12] > 0:
                    b_ += _place_tail(c, wm, Mlf, f, pi[i, 7], pi[i, 8], pf[i, 6], pf[i, 7], pf[i, 8], pf[i, 9], pi[i, 11],
                                      tab, me, E, F, pi[i, 9], integer_below, g_n, g_m, a_n, a_m)
            bl[ch, t] += b_
            x = cross[i]
            if st and x > 0.0:
                m_lr = m_t + m_p - Mej                 # the remnant of one event
                if phi[i] < 0.0:                       # crosses the lower edge, at the edge's mass
                    mu = min(m_lr, me[k] * (1.0 - 1e-12))
                    dest = k - 1
                else:                                  # accretion: crosses the upper edge
                    mu = max(m_lr, me[k + 1] * (1.0 + 1e-12))
                    dest = k + 1 if k + 1 < n else -2
                if dest == -2:
                    continue
                g_n[k] -= x
                g_m[k] -= x * mu
                if dest < 0:
                    bl[ch, t] += x * mu
                else:
                    g_n[dest] += x
                    g_m[dest] += x * mu
    for ch in range(nch):
        gain_n += gn[ch]
        gain_m += gm[ch]
        below += bl[ch]
        removed += rm[ch]
        tail_in += ti[ch]
        eroded += er[ch]
        if ch > 0:
            an[0] += an[ch]
            am[0] += am[ch]
    for g in range(ncl):
        _expand_amplitudes(an[0, g], am[0, g], E[g], F[g], gain_n[cls_pop[g]], gain_m[cls_pop[g]])


@njit(cache=True)
def _rebin(N, M, medges, integer_below, below):
    """Keep every bin's mean body mass within its edges after erosion (or accretion) moved it.

    Where the mean of bin k fell below its lower edge, just enough bodies move to bin k-1, each
    with the mean mass of a log-uniform distribution over bin k-1, for the remaining bodies'
    mean to sit at the edge again (whole bodies below ``integer_below``; everything if the mean
    fell below that mass). This is a flux: erosion moves bodies down at the rate it removes
    mass. Above the upper edge the same moves bodies up. Bodies leaving the smallest bin are
    booked in ``below``. Returns the number of moves.
    """
    moves = 0
    P, n = N.shape
    for p in range(P):
        me = medges[p]
        rat = me[1] / me[0]
        lu = (rat - 1.0) / np.log(rat)          # log-uniform mean of a bin / its lower edge
        for k in range(n - 1, -1, -1):          # top down: moved bodies are re-checked below
            if N[p, k] <= 0.0:
                continue
            mean = M[p, k] / N[p, k]
            if mean < me[k]:
                mu = me[k] / rat * lu            # mean of bin k-1
                edge = me[k] * (1.0 + 1e-12)
                if mean <= mu:
                    nm, mm = N[p, k], M[p, k]
                else:
                    nm = (N[p, k] * edge - M[p, k]) / (edge - mu)
                    if N[p, k] < integer_below:
                        nm = min(np.ceil(nm), N[p, k])
                    mm = nm * mu if nm < N[p, k] else M[p, k]
            elif mean >= me[k + 1] and k < n - 1:
                mu = me[k + 1] * lu              # mean of bin k+1
                edge = me[k + 1] * (1.0 - 1e-12)
                if mean >= mu:
                    nm, mm = N[p, k], M[p, k]
                else:
                    nm = (M[p, k] - N[p, k] * edge) / (mu - edge)
                    if N[p, k] < integer_below:
                        nm = min(np.ceil(nm), N[p, k])
                    mm = nm * mu if nm < N[p, k] else M[p, k]
            else:
                continue
            moves += 1
            N[p, k] -= nm
            M[p, k] -= mm
            if N[p, k] <= 0.0:
                N[p, k] = 0.0
                mm += M[p, k]
                M[p, k] = 0.0
            dest = k - 1 if mean < me[k] else k + 1
            if dest < 0:
                below[p] += mm
            else:
                N[p, dest] += nm
                M[p, dest] += mm
        # a second, bottom-up pass for bodies moved up into a bin whose mean then exceeds it
        for k in range(n - 1):
            if N[p, k] > 0.0 and M[p, k] / N[p, k] >= me[k + 1]:
                N[p, k + 1] += N[p, k]
                M[p, k + 1] += M[p, k]
                N[p, k] = 0.0
                M[p, k] = 0.0
                moves += 1
    return moves


def _round(rng, lam, rounding):
    """Integer draws with mean ``lam`` (>= 0): stochastic rounding or Poisson."""
    if rounding == "poisson":
        out = np.zeros_like(lam)
        small = lam < 1e12
        out[small] = rng.poisson(lam[small])
        big = ~small
        if np.any(big):
            out[big] = np.maximum(np.round(lam[big] + np.sqrt(lam[big]) * rng.standard_normal(np.count_nonzero(big))), 0)
        return out
    fl = np.floor(lam)
    return fl + (rng.random(lam.size) < (lam - fl))


@njit(cache=True)
def _draw_counts(active, rate, phi, dt, u, counts, cross, realised):
    """Collisions of every pair in a step of ``dt`` by stochastic rounding of rate dt (floor, plus
    one if the uniform deviate ``u[2 i]`` is below the fraction) and, of those whose remnant
    stays, how many cross a bin edge (count |phi| rounded with ``u[2 i + 1]``). Only the pairs
    listed in ``active`` (those with a non-zero rate, :func:`_step_rates`) are visited; the
    others get none. The pairs with at least one collision are listed, in order, in
    ``realised``; returns their number."""
    counts[:] = 0.0
    cross[:] = 0.0
    nr = 0
    for ii in range(active.size):
        i = active[ii]
        lam = rate[i] * dt
        c = np.floor(lam)
        if u[2 * i] < lam - c:
            c += 1.0
        if c > 0.0:
            counts[i] = c
            realised[nr] = i
            nr += 1
            if phi[i] != 0.0:
                x = c * abs(phi[i])
                fx = np.floor(x)
                if u[2 * i + 1] < x - fx:
                    fx += 1.0
                cross[i] = min(fx, c)
    return nr


@njit(cache=True)
def _tail_counts(N, lc, De0, De1, Dedges, depth, smin, smax, integer_below, out, slopes):
    """Bodies in the tail bins (edges ``Dedges``, the deepest ``depth[p]`` used) of every population
    whose smallest bin is occupied: N(>D) = A D^s below the grid, s the least-squares slope of
    ln N_k against ln D_k (bin centres ``lc``) over the occupied bins of the fit window (-2.5 with
    fewer than three), limited to [smin, smax], and A matching the fitted line at bin 0 (lower
    edges De0, De1); whole bodies below ``integer_below``."""
    P, T = out.shape
    m = lc.size
    for p in range(P):
        d = depth[p]
        if d == 0 or N[p, 0] < 1.0:
            continue
        k = 0
        sx = 0.0
        sy = 0.0
        for j in range(m):
            if N[p, j] > 0.0:
                k += 1
                sx += lc[j]
                sy += np.log(N[p, j])
        if k >= 3:
            mx = sx / k
            my = sy / k
            sxy = 0.0
            sxx = 0.0
            for j in range(m):
                if N[p, j] > 0.0:
                    dx = lc[j] - mx
                    sxy += dx * (np.log(N[p, j]) - my)
                    sxx += dx * dx
            s = sxy / sxx
            N0 = np.exp(my + s * (lc[0] - mx))
        else:
            s = -2.5
            N0 = N[p, 0]
        s = min(max(s, smin), smax)
        slopes[p] = s
        A = N0 / (De0 ** s - De1 ** s)
        for j in range(T - d, T):
            c = A * (Dedges[p, j] ** s - Dedges[p, j + 1] ** s)
            out[p, j] = np.floor(c + 0.5) if c < integer_below else c


# --------------------------------------------------------------------------------------------
@dataclass
class SeedResult:
    """One seed's run: output times [s] (the first is t_start, the initial state), bodies and
    mass per bin (times x populations x bins),
    booked mass flows per population at each output time (cumulative since t_start) [kg],
    breakups, and run statistics."""

    seed: int
    times: np.ndarray
    number: np.ndarray
    mass: np.ndarray
    budget: dict
    breakups: np.ndarray
    stats: dict


BREAKUP_DTYPE = np.dtype([("time", "f8"), ("dt", "f8"), ("target_population", "i4"), ("projectile_population", "i4"),
                          ("D_target", "f8"), ("D_projectile", "f8"), ("Q_over_QD", "f8"),
                          ("M_lr_over_M_tot", "f8"), ("M_lf_over_M_tot", "f8"), ("q", "f8"), ("count", "f8")])
BUDGET_KEYS = ("below_grid", "from_tail", "decayed", "transported_out", "transported_in", "roundoff")


def _breakup_fractions(flr, flf):
    """M_lr/M_tot and M_lf/M_tot of one event as :func:`collisional.outcomes._remnant` sets them
    (clipped; no remnant where M_lr <= M_lf)."""
    flr = np.clip(flr, 0, 1)
    flf = np.minimum(np.clip(flf, 0, 1), 1 - flr)
    return np.where(flr <= flf, 0.0, flr), flf


@dataclass
class PairTable:
    """Every colliding pair of bins (the pairs whose collisions are not switched off) with the
    outcome of one collision, fixed for the run (:meth:`Engine.outcomes`): target and projectile
    population, bin (``K``; ``G`` the projectile's bin, < 0 in the tail, ``L`` = G + tail depth),
    nominal masses ``Mt``, ``mp`` [kg] and diameters ``Dt``, ``Dp`` [m], x = Q/Q*_D, the relation's
    (f_lr, f_lf, q), ``sig`` = P_i (D_t + D_p)^2 / 4 [1/s], and the per-event placement of
    :func:`_pair_static` (remnant, largest fragment, tail tables ``tab`` from row ``offsets``, the exponent
    class ``cls`` of the tail's power law with its edge powers ``E``, ``F`` and population
    ``cls_pop``; ``big``: the pairs listed as breakups, targets of at least ``breakup_d_min`` whose
    largest remnant keeps at most ``breakup_max_lr`` of the mass (fixed per pair);
    ``pf``, ``pi``: the per-pair values :func:`_apply` reads, one record per pair; ``blocks``: the
    first pair of every run of pairs with the same target population, projectile population and
    target bin, and the number of pairs at the end, for :func:`_step_rates`)."""

    tp: np.ndarray
    pp: np.ndarray
    K: np.ndarray
    L: np.ndarray
    G: np.ndarray
    is_self: np.ndarray
    Mt: np.ndarray
    mp: np.ndarray
    Dt: np.ndarray
    Dp: np.ndarray
    x: np.ndarray
    flr: np.ndarray
    flf: np.ndarray
    q: np.ndarray
    sig: np.ndarray
    stays: np.ndarray
    Mlr: np.ndarray
    Mlf: np.ndarray
    Mej: np.ndarray
    lr_bin: np.ndarray
    lf_bin: np.ndarray
    head_below: np.ndarray
    dlog: np.ndarray
    jlo: np.ndarray
    ja: np.ndarray
    C: np.ndarray
    tot: np.ndarray
    Kn: np.ndarray
    Km: np.ndarray
    qa: np.ndarray
    cls: np.ndarray
    E: np.ndarray
    F: np.ndarray
    cls_pop: np.ndarray
    big: np.ndarray
    offsets: np.ndarray
    tab: np.ndarray
    pf: np.ndarray
    pi: np.ndarray
    blocks: np.ndarray


class Engine:
    """Static structure of a run (pair lists, tails, tables); :meth:`run` evolves one seed."""

    def __init__(self, spec: ModelSpec):
        spec.validate()
        self.spec = spec
        g = spec.grid
        self.n = n = g.n
        self.npop = P = len(spec.populations)
        self.rho = np.array([p.density for p in spec.populations])
        self.medges = np.ascontiguousarray(np.stack([g.mass_edges(r) for r in self.rho]))
        self.m_nominal = np.stack([g.nominal_mass(r) for r in self.rho])
        self.D_nominal = sphere_diameter(self.m_nominal, self.rho[:, None])
        self.lnr = np.log(self.medges[:, 1] / self.medges[:, 0])
        self._build_tails()
        self._build_pairs()
        self._static = None

    # ---- tails ------------------------------------------------------------------------------
    def _self_speed(self, p):
        v = self.spec.v_imp
        if self.spec.p_i[p, p] > 0:
            return v[p, p]
        vv = np.concatenate((v[p][self.spec.p_i[p] > 0], v[:, p][self.spec.p_i[:, p] > 0]))
        return float(vv.max()) if vv.size else 5e3

    def _build_tails(self):
        spec, tail, n = self.spec, self.spec.tail, self.n
        depths = []
        for p, pop in enumerate(spec.populations):
            if not tail.enabled:
                depths.append(0)
                continue
            qs = tail.q_star if tail.q_star is not None else float(pop.qstar(spec.grid.centers[0]))
            m0 = self.m_nominal[p, 0]
            v = self._self_speed(p)
            m_min = 2.0 * qs * m0 / (v * v * tail.safety)
            lo_edge = self.medges[p, 0]
            k = 0 if m_min >= lo_edge else int(math.ceil(math.log(lo_edge / m_min) / math.log(tail.mass_ratio)))
            depths.append(min(k, int(tail.max_bins)))
        self.tail_depth = np.array(depths, dtype=np.int64)
        self.T = T = int(self.tail_depth.max()) if depths else 0
        # tail mass edges, ascending, ending at the grid's lowest edge; nominal = geometric centres
        self.tail_medges = np.zeros((self.npop, T + 1))
        for p in range(self.npop):
            self.tail_medges[p] = self.medges[p, 0] / tail.mass_ratio ** np.arange(T, -1, -1)
        self.tail_mass = np.sqrt(self.tail_medges[:, 1:] * self.tail_medges[:, :-1])
        self.tail_D = sphere_diameter(self.tail_mass, self.rho[:, None])
        self.tail_Dedges = sphere_diameter(self.tail_medges, self.rho[:, None])
        r = spec.grid.ratio
        self.j_fit = max(1, min(n - 1, int(round(tail.fit_decades * math.log(10.0) / math.log(r)))))
        self.ln_mass_ratio = math.log(spec.grid.mass_ratio)
        # _tail_counts' fixed arguments: ln of the fit window's centres, the smallest bin's edges
        self._tail_fit = (np.log(spec.grid.centers[: self.j_fit + 1]), float(spec.grid.edges[0]),
                          float(spec.grid.edges[1]))

    def tail_counts(self, N):
        """Bodies in each tail bin (populations x T) extrapolated from the smallest bins, and the
        tail slopes (NaN where a population has no tail)."""
        out, slopes = np.zeros((self.npop, self.T)), np.full(self.npop, np.nan)
        if self.T:
            _tail_counts(N, *self._tail_fit,
                         self.tail_Dedges, self.tail_depth, float(self.spec.tail.slope_range[0]),
                         float(self.spec.tail.slope_range[1]), INTEGER_BELOW, out, slopes)
        return out, slopes

    # ---- pairs ------------------------------------------------------------------------------
    def _build_pairs(self):
        n, T, P = self.n, self.T, self.npop
        tp, pp, K, L = [], [], [], []
        kk, ll = np.meshgrid(np.arange(n), np.arange(T + n), indexing="ij")
        G = ll - T
        for t in range(P):
            for p in range(P):
                if self.spec.p_i[p, t] <= 0:
                    continue
                mask = (G < kk) | ((G == kk) & (p >= t))
                k_, l_ = kk[mask], ll[mask]
                tp.append(np.full(k_.size, t)), pp.append(np.full(k_.size, p)), K.append(k_), L.append(l_)
        cat = (lambda xs, dt=np.int32: np.ascontiguousarray(np.concatenate(xs).astype(dt)) if xs else np.zeros(0, dt))
        self.ptp, self.ppp, self.pK, self.pL = cat(tp), cat(pp), cat(K), cat(L)
        self.pG = self.pL - T
        self.p_self = (self.ptp == self.ppp) & (self.pG == self.pK)
        self.pP = self.spec.p_i[self.ppp, self.ptp]
        self.pv = self.spec.v_imp[self.ppp, self.ptp]
        self.speeds, inv = np.unique(self.pv, return_inverse=True) if self.pv.size else (np.array([5e3]), np.zeros(0))
        self.p_speed = np.ascontiguousarray(inv.astype(np.int64))
        self.n_pairs = self.ptp.size

    # ---- the outcomes of every pair, fixed for the run ------------------------------------------
    def outcomes(self, fragmentation=None) -> "PairTable":
        """The collision rate coefficient and the outcome of one collision of every pair of bins
        (:class:`PairTable`), for the bins' nominal bodies: Q, Q*_D, the relation and the
        fragment distribution do not change in time, only the number of collisions does.
        ``fragmentation`` defaults to the spec's (a per-seed sampled model gets its own)."""
        frag = self.spec.fragmentation if fragmentation is None else fragmentation
        if self._static is not None and self._static[0] is frag:
            return self._static[1]
        spec = self.spec
        mext = np.concatenate((self.tail_mass, self.m_nominal), axis=1)
        Dext = np.concatenate((self.tail_D, self.D_nominal), axis=1)
        qstar = np.stack([np.asarray(pop.qstar(self.D_nominal[t]), float) for t, pop in enumerate(spec.populations)])
        tp, pp, K, L = self.ptp, self.ppp, self.pK, self.pL
        Mt, mp, Dt, Dp = self.m_nominal[tp, K], mext[pp, L], self.D_nominal[tp, K], Dext[pp, L]
        x = 0.5 * mp * self.pv * self.pv / (Mt * qstar[tp, K])
        flr, flf, q = self._relation(frag, x, Dt, Dp)
        m = tp.size
        args = (tp, K, self.pG, Mt, mp, flr, flf, q)
        lengths = np.zeros(m + 1, np.int64)          # per pair: lengths[i + 1], its table rows
        keep = self._static_pass(args, lengths, fill=False)[0]
        sel = np.flatnonzero(keep)
        args = tuple(np.ascontiguousarray(a[sel]) for a in args)
        offsets = np.concatenate(([0], np.cumsum(lengths[1:][sel])))
        out = self._static_pass(args, offsets, fill=True)
        names = ("keep", "stays", "Mlr", "Mlf", "Mej", "lr_bin", "lf_bin", "head_below", "dlog",
                 "jlo", "ja", "C", "tot", "Kn", "Km", "qa", "tab")
        d = dict(zip(names, out))
        d.pop("keep")
        # exponent classes of the power-law tails: q2 of every population, then each (population, q)
        q2 = float(spec.small_slope)
        own = d["qa"] != q2
        shallow, inv = np.unique(np.stack((args[0][own].astype(np.float64), d["qa"][own]), axis=1), axis=0,
                                 return_inverse=True)       # sorted by population, then q
        cls_pop = np.concatenate((np.arange(self.npop), shallow[:, 0])).astype(np.int64)
        cls_q = [q2] * self.npop + list(shallow[:, 1])
        d["cls"] = args[0].astype(np.int32)
        d["cls"][own] = self.npop + inv.reshape(-1)
        EF = [edge_powers(self.medges[t], qa) for t, qa in zip(cls_pop, cls_q)]
        d["E"], d["F"] = (np.ascontiguousarray(np.stack(x)) for x in zip(*EF))
        d["cls_pop"] = cls_pop
        pairs = dict(tp=tp, pp=pp, K=K, L=L, G=self.pG, is_self=self.p_self, Dt=Dt, Dp=Dp, x=x, flr=flr, flf=flf,
                     q=q, sig=self.pP * 0.25 * (Dt + Dp) ** 2)
        flr_b, flf_b = _breakup_fractions(pairs["flr"][sel], pairs["flf"][sel])
        d["big"] = np.flatnonzero((pairs["Dt"][sel] >= spec.breakup_d_min) & (flr_b <= spec.breakup_max_lr))
        d["pf"] = np.ascontiguousarray(np.stack([args[3], args[4]] + [d[k] for k in ("Mlr", "Mlf", "Mej", "head_below",
                                                                                      "C", "tot", "Kn", "Km")], axis=1))
        d["pi"] = np.ascontiguousarray(np.stack(
            [pairs[k][sel] for k in ("tp", "pp", "K", "L", "G")] + [d[k] for k in ("lr_bin", "lf_bin", "jlo", "ja", "cls")]
            + [d["stays"], offsets[:-1], np.diff(offsets)], axis=1).astype(np.int32))
        tpk = np.stack([pairs[k][sel] for k in ("tp", "pp", "K")], axis=1)
        d["blocks"] = (np.concatenate(([0], 1 + np.flatnonzero(np.any(tpk[1:] != tpk[:-1], axis=1)), [tpk.shape[0]]))
                       if tpk.shape[0] else np.zeros(1, np.int64))
        table = PairTable(offsets=offsets, Mt=args[3], mp=args[4],
                          **{k: np.ascontiguousarray(v[sel]) for k, v in pairs.items()}, **d)
        self._static = (frag, table)
        return table

    def _relation(self, frag, x, Dt, Dp):
        """(f_lr, f_lf, q) of every pair from the relation (tables in log10 x or direct calls)."""
        m = x.size
        if self.spec.tabulate_relation:
            tab, eff = frag.tables(self.speeds)
            w = np.ascontiguousarray(frag.weights(self.D_nominal), dtype=np.float64)
            flr, flf, q = np.empty(m), np.empty(m), np.empty(m)
            _lookup(x, Dp, Dt, np.ones(m, np.bool_), self.ptp, self.pK, self.p_speed, w, tab, eff, frag.TABLE_LX0,
                    frag.TABLE_DLX, frag._log_ratio[0], frag._log_ratio[1] - frag._log_ratio[0], frag._fraction,
                    Q_RANGE[0], Q_RANGE[1], flr, flf, q)
            return flr, flf, q
        flr, flf, q = (np.array(a, dtype=np.float64) for a in frag.evaluate(x, Dp / Dt, self.pv, Dt))
        bad = ~(np.isfinite(flr) & np.isfinite(flf) & np.isfinite(q))
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"relation {frag.name} returned a non-finite value for x = {x[i]:g} "
                             f"(target D = {Dt[i]:g} m, projectile d = {Dp[i]:g} m, v = {self.pv[i]:g} m/s)")
        return flr, flf, np.clip(q, *Q_RANGE)

    def _static_pass(self, args, offsets, *, fill):
        m = args[0].size
        total = int(offsets[-1]) if fill else 0
        scal = [np.zeros(m, dt) for dt in (np.bool_, np.bool_, float, float, float, np.int32, np.int32, float, float,
                                            np.int32, np.int32, float, float, float, float, float)]
        tab = np.zeros((total, TABLE_COLUMNS))
        _pair_static(*args, float(self.spec.small_slope), self.medges, float(self.spec.integer_below),
                     tail_c_max(self.spec.tail_normalisation), tail_edge_turnover(self.spec.tail_turnover),
                     bool(self.spec.tail.skip_mass_adding), fill, offsets, *scal, tab)
        return scal + [tab]

    def _decay_rate(self, D, N):
        """Per-body removal rate [1/s] of every bin by dynamical decay, 1/tau(D) at the bins' mean
        diameters D (the Boulder code's current radii)."""
        lam = np.zeros((self.npop, self.n))
        for p, pop in enumerate(self.spec.populations):
            occ = N[p] > 0
            if pop.decay is None or not np.any(occ):
                continue
            if isinstance(pop.decay, DecayTable):
                tau = pop.decay(D[p][occ], extrapolate=pop.decay_extrapolate)
            else:
                tau = np.asarray(pop.decay(D[p][occ]), float)
            if np.any(~(tau > 0)):
                raise ValueError(f"population {pop.name!r}: decay time tau(D) must be > 0")
            lam[p][occ] = 1.0 / tau
        return lam

    def _population_decay(self, t0, t1):
        """Fraction of each population removed between t0 and t1 by its population-decay factor."""
        return np.array([0.0 if pop.population_decay is None else float(pop.population_decay(t0, t1))
                         for pop in self.spec.populations])

    # ---- one attempted step -------------------------------------------------------------------
    def _draw(self, rng, rate, phi, active, lam_dec, N, t, dt):
        """Integer collision counts of every pair (``active``: the pairs with a non-zero rate), the
        pairs with at least one (ascending) and dynamically removed bodies of every bin."""
        rounding = self.spec.numerics.rounding
        if rounding == "poisson":
            counts = _round(rng, rate * dt, rounding)
            cross = np.zeros_like(counts)
            c = (counts > 0) & (phi != 0.0)
            if np.any(c):
                cross[c] = np.minimum(_round(rng, counts[c] * np.abs(phi[c]), rounding), counts[c])
            realised = np.flatnonzero(counts > 0.0)
        else:
            counts, cross, realised = np.empty(rate.size), np.empty(rate.size), np.empty(active.size, np.int64)
            realised = realised[:_draw_counts(active, rate, phi, dt, rng.random(2 * rate.size), counts,
                                              cross, realised)]
        f_pop = np.minimum(self._population_decay(t, t + dt), 1.0)
        p_dec = -np.expm1(-lam_dec * dt + np.log1p(-f_pop)[:, None]) if np.all(f_pop < 1) else \
            np.where(f_pop[:, None] >= 1, 1.0, -np.expm1(-lam_dec * dt))
        n_dec = np.zeros_like(N)
        occ = N > 0
        if np.any(p_dec[occ] > 0):
            n_dec[occ] = np.minimum(_round(rng, N[occ] * p_dec[occ], rounding), N[occ])
        return counts, cross, realised, n_dec

    def _advance(self, pt, counts, cross, realised, phi, n_dec, N, M, mean):
        """State after applying ``counts`` and ``n_dec``; returns (newN, newM, flows, eroded) or
        None if a bin would be left with negative bodies or mass."""
        spec, P, n = self.spec, self.npop, self.n
        gain_n, gain_m, removed, eroded = (np.zeros((P, n)) for _ in range(4))
        below, tail_in = np.zeros(P), np.zeros(P)
        _apply(realised, counts, cross, phi, pt.pf, pt.pi, pt.tab, self.medges, pt.E, pt.F, pt.cls_pop, float(spec.integer_below),
               mean, self.tail_mass, gain_n, gain_m, below, removed, tail_in, eroded)
        removed += n_dec
        newN = N - removed + gain_n
        newM = M - removed * mean + gain_m
        dec_mass = (n_dec * mean).sum(axis=1)
        trans_in, trans_out = np.zeros(P), np.zeros(P)
        if spec.transport is not None and np.any(n_dec > 0):
            for a in range(P):
                for b in range(P):
                    f = spec.transport[a, b]
                    if f <= 0 or a == b:
                        continue
                    moved = np.floor(n_dec[a] * f + 0.5)   # moved bodies keep their mass and bin
                    newN[b] += moved
                    newM[b] += moved * mean[a]
                    trans_out[a] += (moved * mean[a]).sum()
                    trans_in[b] += (moved * mean[a]).sum()
        # whole bodies below 1e4 (the Boulder convention)
        newN = np.where(newN < spec.integer_below, np.round(newN), newN)
        if np.any(newN < 0) or np.any(newM < -1e-9 * np.maximum(M, 1e-300)):
            return None
        empty = newN <= 0
        roundoff = np.where(empty, newM, 0.0).sum(axis=1)
        newM = np.where(empty, 0.0, np.maximum(newM, 0.0))
        if np.any((newN > 0) & (newM <= 0)):
            return None
        moves = _rebin(newN, newM, self.medges, float(spec.integer_below), below)
        flows = dict(below_grid=below, from_tail=tail_in, decayed=dec_mass - trans_out, transported_out=trans_out,
                     transported_in=trans_in, roundoff=roundoff, moves=moves)
        return newN, newM, flows, eroded

    def _net_loss(self, N, M, newN, newM):
        """Fractions of bodies and of mass each bin lost (net, gains included) in a step."""
        with np.errstate(divide="ignore", invalid="ignore"):
            fn = np.where(N > 0, np.maximum(N - newN, 0.0) / N, 0.0)
            fm = np.where(M > 0, np.maximum(M - newM, 0.0) / M, 0.0)
        return fn, fm

    # ---- the loop -------------------------------------------------------------------------------
    def run(self, seed: int, *, progress=None, label: str = "") -> SeedResult:
        """Evolve from the initial state with ``seed``; ``progress(t, info)`` is called every step."""
        import numba
        threads = self.spec.numerics.threads
        before = numba.get_num_threads()
        if threads:
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        try:
            return self._run(seed, progress, label)
        finally:
            numba.set_num_threads(before)

    def _run(self, seed, progress, label) -> SeedResult:
        spec, num = self.spec, self.spec.numerics
        rng = np.random.default_rng(seed)
        self.fragmentation = spec.fragmentation.sampled(rng) if spec.sample_relation else spec.fragmentation
        n, P = self.n, self.npop
        N = np.stack([p.number for p in spec.populations]).astype(np.float64)
        M = np.stack([p.mass for p in spec.populations]).astype(np.float64)
        outs = spec.output_times
        T_out = outs.size
        # row 0 holds the initial state at t_start, row i + 1 the output at outs[i]
        rec_N, rec_M = np.zeros((T_out + 1, P, n)), np.zeros((T_out + 1, P, n))
        rec_N[0], rec_M[0] = N, M
        booked = {k: np.zeros(P) for k in BUDGET_KEYS}
        rec_budget = {k: np.zeros((T_out + 1, P)) for k in BUDGET_KEYS}
        breakups = []
        t = spec.t_start
        dt_prop = min(num.dt_initial, num.dt_max)
        steps = rejected = rebinned = 0
        worst_mass_error = worst_loss = 0.0
        min_dt, max_dt = np.inf, 0.0
        limiters = {"loss": 0, "dt_max": 0, "growth": 0, "output": 0}
        i_out = 0
        wall0 = _time.perf_counter()
        pt = self.outcomes(self.fragmentation)
        rate, phi, active_buf = np.empty(pt.tp.size), np.empty(pt.tp.size), np.empty(pt.tp.size, np.int64)
        while i_out < T_out:
            if steps >= num.max_steps:
                raise RuntimeError(f"run stopped at t = {t / YEAR:.6g} yr after {steps} steps (numerics.max_steps)")
            mean = np.where(N > 0, M / np.where(N > 0, N, 1.0), self.m_nominal)
            lam_dec = self._decay_rate(sphere_diameter(mean, self.rho[:, None]), N)
            Next = np.concatenate((self.tail_counts(N)[0], N), axis=1)
            # expected bodies leaving each bin per unit time (targets whose remnant lands elsewhere,
            # projectiles, crossings, decay): gates the number-loss check
            leaving, crossing, craters = (np.zeros((P, n)) for _ in range(3))
            active = active_buf[:_step_rates(pt.blocks, pt.sig, pt.is_self, pt.tp, pt.pp, pt.K, pt.L, pt.G, pt.stays,
                                             pt.dlog, N, Next, self.ln_mass_ratio, self.lnr, rate, phi, leaving,
                                             crossing, craters, active_buf)]
            leaving += crossing + lam_dec * N
            with np.errstate(divide="ignore", invalid="ignore"):
                c_rate = np.where(N >= 1, crossing / np.where(N >= 1, N, 1.0), 0.0).max(initial=0.0)
            dt = dt_prop
            if c_rate > 0 and num.max_courant / c_rate < dt:
                dt = num.max_courant / c_rate
            to_output = outs[i_out] - t <= dt * (1 + 1e-9)
            if to_output:
                dt = outs[i_out] - t
            failure = None
            while True:
                if dt < num.dt_min and not to_output:
                    raise RuntimeError(self._diagnose_small_step(t, dt, failure))
                counts, cross, realised, n_dec = self._draw(rng, rate, phi, active, lam_dec, N, t, dt)
                res = self._advance(pt, counts, cross, realised, phi, n_dec, N, M, mean)
                if res is None:
                    failure = "a bin would be left with negative bodies or mass"
                else:
                    newN, newM, flows, eroded = res
                    fn, fm = self._net_loss(N, M, newN, newM)
                    loss = np.where(leaving * dt >= num.min_events, np.maximum(fn, fm), 0.0)
                    # cratering erosion of bodies that stay in their bin: many small events
                    with np.errstate(divide="ignore", invalid="ignore"):
                        fe = np.where((M > 0) & (craters * dt >= num.min_events), eroded / M, 0.0)
                    loss = np.maximum(loss, fe)
                    worst = float(loss.max(initial=0.0))
                    if worst <= num.max_loss_fraction:
                        break
                    p_, k_ = np.unravel_index(int(np.argmax(loss)), loss.shape)
                    failure = (f"bin {k_} (D = {self.D_nominal[p_, k_]:.4g} m, N = {N[p_, k_]:.4g}) of population "
                               f"{spec.populations[p_].name!r} lost {100 * worst:.3g}% net")
                rejected += 1
                dt *= 0.5
                to_output = False
            # per-step mass check: the change of the tracked mass equals the booked flows
            M_before = M.sum()
            expected = (flows["from_tail"].sum() - flows["below_grid"].sum() - flows["decayed"].sum()
                        - flows["roundoff"].sum())
            err = abs(newM.sum() - M_before - expected) / max(M_before, 1e-300)
            worst_mass_error = max(worst_mass_error, err)
            if err > 1e-9:
                raise RuntimeError(f"mass budget broken at t = {t / YEAR:.6g} yr: relative error {err:.3g}")
            for k in BUDGET_KEYS:
                booked[k] += flows[k]
            rebinned += flows["moves"]
            worst_loss = max(worst_loss, worst)
            self._record_breakups(breakups, pt, counts, t, dt)
            N, M = newN, newM
            t += dt
            steps += 1
            min_dt, max_dt = min(min_dt, dt), max(max_dt, dt)
            if to_output:
                t = outs[i_out]
                rec_N[i_out + 1], rec_M[i_out + 1] = N, M
                for k in BUDGET_KEYS:
                    rec_budget[k][i_out + 1] = booked[k]
                i_out += 1
            # next step: grow, or shrink to the loss target (Boulder's dtstern rule)
            grow = num.dt_growth if worst <= 0 else min(num.dt_growth, num.target_loss / worst)
            proposal = max(dt, num.dt_min) * grow
            if proposal >= num.dt_max:
                dt_prop, lim = num.dt_max, "dt_max"
            else:
                dt_prop, lim = proposal, ("growth" if grow >= num.dt_growth else "loss")
            limiters["output" if to_output else lim] += 1
            if progress is not None:
                progress(t, f"{label}dt={dt / YEAR:.3g} yr")
        stats = dict(steps=steps, rejected_steps=rejected, rebinned_bins=rebinned,
                     wall_time=_time.perf_counter() - wall0, worst_step_mass_error=worst_mass_error,
                     worst_accepted_loss=worst_loss,
                     min_dt=min_dt, max_dt=max_dt, n_pairs=self.n_pairs, tail_bins=self.tail_depth.copy(),
                     **{f"steps_limited_by_{k}": v for k, v in limiters.items()})
        breakups = np.concatenate(breakups) if breakups else np.zeros(0, dtype=BREAKUP_DTYPE)
        times = np.concatenate(([spec.t_start], outs))
        return SeedResult(int(seed), times, rec_N, rec_M, rec_budget, breakups, stats)

    def _record_breakups(self, out, pt, counts, t, dt):
        idx = pt.big[counts[pt.big] > 0]
        if idx.size == 0:
            return
        flr, flf = _breakup_fractions(pt.flr[idx], pt.flf[idx])
        rec = np.zeros(idx.size, dtype=BREAKUP_DTYPE)
        rec["time"], rec["dt"] = t + 0.5 * dt, dt
        rec["target_population"], rec["projectile_population"] = pt.tp[idx], pt.pp[idx]
        rec["D_target"], rec["D_projectile"] = pt.Dt[idx], pt.Dp[idx]
        rec["Q_over_QD"], rec["M_lr_over_M_tot"], rec["M_lf_over_M_tot"] = pt.x[idx], flr, flf
        rec["q"], rec["count"] = pt.q[idx], counts[idx]
        out.append(rec)

    def _diagnose_small_step(self, t, dt, failure):
        num = self.spec.numerics
        head = f"step size fell below numerics.dt_min = {num.dt_min / YEAR:g} yr at t = {t / YEAR:.6g} yr: "
        if failure is None:          # the erosion flux's limit asked for it before any attempt
            return head + (f"the edge-crossing limit numerics.max_courant = {num.max_courant:g} needs "
                           f"dt = {dt / YEAR:.3g} yr")
        return head + (f"the attempt at dt = {2 * dt / YEAR:.3g} yr failed because {failure} "
                       f"(limit numerics.max_loss_fraction = {num.max_loss_fraction:g})")
