"""The fragments of one collision, placed into size bins with an exact mass budget.

A collision of a target M_t with a projectile m_p (M_tot = M_t + m_p) at scaled energy x
gives, from a parametric relation of :mod:`fits.relations`, the largest remnant M_lr, the
largest fragment M_lf (fractions of M_tot) and the cumulative slope q of the fragments.
The same relation covers cratering (x << 1: M_lr close to M_tot) and catastrophic events.

Fragment model (per event; D_lf the diameter of the largest fragment, u = D/D_lf):

* the largest remnant is one body of mass M_lr (none if M_lr <= M_lf: supercatastrophic
  impacts have no remnant distinct from the fragments, as in the Boulder code);
* the largest fragment is one body of mass M_lf;
* the rest, M_rest = M_tot - M_lr - M_lf, follows N(>u) = C u^q below D_lf (the tail holds
  N(>u) - C bodies in [u, 1]; with C = 1 the largest fragment is the law's first body), turning
  over at u_t to the shallower Dohnanyi-like slope q2 (default -2.5; Morbidelli et al. 2009) so that a
  steep q carries a finite mass. The turnover u_t (and, where no turnover can close the budget,
  the normalisation C) is solved in closed form so that the tail's mass is exactly M_rest:
  with a = -q/(q+3), b = -q2/(q2+3) and w = u_t^(q+3) the tail's mass is
  M_lf C [a (1 - w) + b w], linear in w.
  - q < q2: C = 1 and w from M_rest = M_lf [a + (b - a) w]; if even a pure q2 tail from D_lf
    (w = 1) holds more than M_rest, C = M_rest / (b M_lf); if a pure q law (w = 0, possible
    for -3 < q) holds less, C = M_rest / (a M_lf).
  - q >= q2 (shallow): a pure power law, C = M_rest / (a M_lf).
  Where C > 1 (a q law from the largest fragment holds less than M_rest), the
  "largest_fragment" normalisation keeps C = 1 and books the rest below the grid (the Boulder
  code's ``ucrm_partition``: the law starts at the largest fragment, the rest of the ejecta
  goes to its dust bin); the default "mass" keeps C > 1 (see :data:`TAIL_NORMALISATIONS`).
  The "bin_edge" turnover (:data:`TAIL_TURNOVERS`) moves u_t up to the grid edge at or above it
  and books what the tail then cannot hold below the grid (the Boulder code's ``ucrm_partition``
  switches to the shallower slope at a bin edge; it makes up to (bin diameter ratio)^(-q-2.5)
  fewer fragments below the turnover than the exact one).

Binning. The tail is walked bin by bin from D_lf downwards. Where the number of bodies that
the ``count`` identical events put into the bins so far is below ``integer_below`` (1e4, the
Boulder code's threshold) the cumulative number per event is floored to an integer and the bin
takes the bodies up to that integer, with the exact mass of the power law between the two cut
diameters; the cut moves on to the next bin. Successive edges are geometric, so u^q at the
edges is a geometric sequence (no transcendental call per bin). Each group of bodies goes to the bin
that holds its mean mass, so a bin's mean body mass stays within its edges. What lies below
the smallest bin's lower edge is returned as ``below`` (computed from the closed form, not as
a remainder), so that M_lr + M_lf + sum(bins) + below = M_tot checks the solution to rounding.

Both walks (floored and continuous) do not depend on the number of events, so they are
tabulated once per collision (:func:`_tail_tables`); placing ``count`` events
(:func:`_place_tail`) reads the floored table down to the threshold integer_below/count and
the continuous one below it, and where the rest of the tail is one power law (below the
turnover, or a pure q law) it adds only that law's amplitude at the first bin:
:func:`_expand_amplitudes` turns the summed amplitudes of all collisions into bins at once.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

#: Cumulative counts below this are floored to whole bodies (the Boulder code's 1e4).
INTEGER_BELOW = 1e4
#: Cumulative slope of the fragments below the turnover (Morbidelli et al. 2009).
DEFAULT_SMALL_SLOPE = -2.5
#: Fragment slopes are clipped to this range before use.
Q_RANGE = (-20.0, -1.0)
#: How a tail whose q law from the largest fragment holds less than M_ej - M_lf is normalised:
#: "mass" scales the law up (C > 1) until it holds all of it; "largest_fragment" keeps
#: N(>D_lf) = 1 (C = 1) and books the rest below the grid, as the Boulder code does.
TAIL_NORMALISATIONS = ("mass", "largest_fragment")
#: Where a steep tail (q < q2) turns over to the slope q2: "exact", at the u_t that makes the
#: tail hold exactly M_ej - M_lf; "bin_edge", at the upper edge of the bin that holds u_t (the
#: Boulder code's ``ucrm_partition``: it walks the q law bin by bin and, at the first bin whose
#: q-law bodies plus a Dohnanyi tail below would exceed the mass, redoes that bin with the
#: Dohnanyi slope from its upper cut; the rest goes to its dust bin). See :func:`_edge_turnover`.
TAIL_TURNOVERS = ("exact", "bin_edge")


def tail_edge_turnover(turnover: str) -> bool:
    """True for the "bin_edge" turnover of :data:`TAIL_TURNOVERS`."""
    if turnover not in TAIL_TURNOVERS:
        raise ValueError(f"tail turnover must be one of {TAIL_TURNOVERS}, got {turnover!r}")
    return turnover == "bin_edge"


def tail_c_max(normalisation: str) -> float:
    """The cap on the tail normalisation C of :func:`_tail_shape` for a ``normalisation``."""
    if normalisation not in TAIL_NORMALISATIONS:
        raise ValueError(f"tail normalisation must be one of {TAIL_NORMALISATIONS}, got {normalisation!r}")
    return np.inf if normalisation == "mass" else 1.0


@njit(cache=True)
def _tail_shape(R, q, q2, c_max):
    """Normalisation C, w = u_t^(q+3), the turnover u_t of a fragment tail holding R M_lf, the
    slope used, and the mass [units of M_lf] the tail cannot hold when C is capped at ``c_max``.

    C > 1 (a pure q law scaled up, R > a) only where a q law from the largest fragment holds
    less than R; ``c_max`` = 1 keeps N(>D_lf) = 1 there, as the Boulder code does (its
    ``ucrm_partition`` normalises the law to the largest fragment and puts the rest of the ejecta
    into its dust bin), and returns the rest R - a as lost; ``c_max`` = inf places all of R.
    """
    if abs(q + 3.0) < 1e-3:               # q = -3 (a = -q/(q+3) singular): use q = -3.001
        q = -3.0 - 1e-3
    a = -q / (q + 3.0)
    b = -q2 / (q2 + 3.0)
    if q >= q2 or (q > -3.0 and R > a):   # a pure q law
        C = R / a
        if C > c_max:
            return c_max, 0.0, 0.0, q, R - c_max * a
        return C, 0.0, 0.0, q, 0.0
    if q < -3.0:                      # a < 0: w in [1, inf) gives masses [b, inf)
        if R >= b:
            w = (R - a) / (b - a)
            return 1.0, w, np.exp(np.log(w) / (q + 3.0)), q, 0.0
        return R / b, 1.0, 1.0, q, 0.0
    # -3 < q < q2, R <= a: a > b, w in [0, 1] gives masses [b, a]
    if R >= b:
        w = (a - R) / (a - b)
        ut = np.exp(np.log(w) / (q + 3.0)) if w > 0.0 else 0.0
        return 1.0, w, ut, q, 0.0
    return R / b, 1.0, 1.0, q, 0.0


@njit(cache=True)
def _edge_turnover(R, C, w, ut, q, q2, u0, r3):
    """Move a tail's turnover u_t up to the grid edge at or above it (the "bin_edge" turnover of
    :data:`TAIL_TURNOVERS`): (w, u_t, lost), ``lost`` the mass [units of M_lf] the tail no longer
    holds (booked below the grid). ``u0`` = D/D_lf at the lower edge of the largest fragment's bin,
    ``r3`` the bins' diameter ratio; the edges below are u0 / r3^i.

    Only a true turnover moves (C = 1, q < q2, u_t strictly between the next edges: 0 < u_t < u0);
    a q2 law from the largest fragment (u_t = 1), a pure q law (u_t = 0) and a turnover inside the
    largest fragment's own bin keep theirs. For q < q2 a q2 law from higher up holds less mass,
    so ``lost`` >= 0.
    """
    if not (C == 1.0 and q < q2 and 0.0 < ut < u0):
        return w, ut, 0.0
    i = np.floor(np.log(u0 / ut) / np.log(r3))
    ue = u0 * np.exp(-i * np.log(r3))
    if ue < ut:                               # rounding: stay at or above u_t
        ue *= r3
    if ue >= u0:
        ue = u0
    we = np.exp((q + 3.0) * np.log(ue))
    a = -q / (q + 3.0)
    b = -q2 / (q2 + 3.0)
    lost = R - C * (a * (1.0 - we) + b * we)
    if lost < 0.0:
        lost = 0.0
    return we, ue, lost


@njit(cache=True)
def _inverse_count(n, C, q, q2, ut):
    """u at which the number of tail fragments in [u, 1] equals n (> 0)."""
    N = n + C
    nt = C * np.exp(q * np.log(ut)) if ut > 0.0 else np.inf
    if N <= nt:
        return np.exp(np.log(N / C) / q)
    return ut * np.exp(np.log(N / nt) / q2)


@njit(cache=True)
def _mass_above(u, C, q, q2, w, ut):
    """Mass [units of M_lf] of tail fragments with D/D_lf in [u, 1]; u = 0 gives the total."""
    a = -q / (q + 3.0)
    b = -q2 / (q2 + 3.0)
    if u >= ut:
        if u <= 0.0:
            return C * a
        return C * a * (-np.expm1((q + 3.0) * np.log(u)))
    if u <= 0.0:
        return C * (a * (1.0 - w) + b * w)
    return C * (a * (1.0 - w) + b * w * (-np.expm1((q2 + 3.0) * (np.log(u) - np.log(ut)))))


@njit(cache=True, inline="always")
def _bin_of_mass(m, medges, guess):
    """Index of the bin [medges[i], medges[i+1]) holding mass m; -1 below, n-1 at the top.
    ``guess`` < 0 starts from the logarithmic estimate (the edges are geometric)."""
    n = medges.size - 1
    if m < medges[0]:
        return -1
    if guess < 0:
        guess = int(np.log(m / medges[0]) / np.log(medges[1] / medges[0]))
    i = min(max(guess, 0), n - 1)
    while i > 0 and m < medges[i]:
        i -= 1
    while i < n - 1 and m >= medges[i + 1]:
        i += 1
    return i


@njit(cache=True)
def _remnant(Mt, mp, flr, flf):
    """(M_lr, M_lf, M_ej) of one event from the relation's fractions of M_tot: the ejecta are
    M_ej = (1 - f_lr) M_tot and M_lr = M_tot - M_ej; no remnant (M_lr = 0, M_ej = M_tot) when
    M_lr <= M_lf; M_lf is limited to M_ej."""
    Mtot = Mt + mp
    flr = min(max(flr, 0.0), 1.0)
    flf = min(max(flf, 0.0), 1.0 - flr)
    Mej = (1.0 - flr) * Mtot
    Mlr = Mtot - Mej
    Mlf = flf * Mtot
    if Mlr <= Mlf:
        Mlr = 0.0
        Mej = Mtot
    if Mlf > Mej:
        Mlf = Mej
    return Mlr, Mlf, Mej


@njit(cache=True)
def _lr_stays(Mlr, Mt, medges, k_target):
    """True if the largest remnant stays in the target's bin ``k_target``: it lies in that bin,
    or it kept at least 1/sqrt(bin mass ratio) of the target's mass (cratering erodes the bin's
    mean body instead of moving one body across the bin edge per event)."""
    if k_target < 0 or Mlr <= 0.0:
        return False
    if Mlr * Mlr >= Mt * Mt * (medges[0] / medges[1]):
        return True
    return _bin_of_mass(Mlr, medges, k_target) == k_target


#: ``_tail_tables`` code of a tail bin that emits nothing in the floored walk.
NO_GROUP = -3
#: Columns of the packed tail tables (see _pack_tables).
TABLE_COLUMNS = 7


@njit(cache=True)
def _tail_tables(Mlf, Mrest, q, q2, medges, lf_bin, integer_below, c_max, edge_turnover, cc, cp, fn, fp, fdn, fdm,
                 fd):
    """Tables of one collision's fragment tail (largest fragment ``Mlf`` in bin ``lf_bin``,
    ``Mrest`` = M_ej - M_lf > 0 in the tail), for :func:`_place_tail`.

    The tail is walked bin by bin from D_lf downwards (index x = lf_bin - j for bin j). Per
    bin: ``cc``/``cp``, the continuous cumulative number of tail fragments per event down to
    the bin's lower edge and their mass [units of M_lf]; ``fn``/``fp``, the same after the bin
    when counts are floored to whole bodies (the state of the floored walk), and ``fdn``,
    ``fdm``, ``fd``, the group of whole bodies the floored walk emits at this bin (number, mass
    [kg], destination bin: -1 below the grid, ``NO_GROUP`` for none). Both walks are independent
    of how many identical events there are; :func:`_place_tail` chooses per bin which one
    applies. Successive edges are geometric, so u^q at the edges is a geometric sequence.

    Returns (jlo, ja, C, tot, Kn, Km, qa, lost): the tables are needed down to bin ``jlo``; in bins
    j <= ``ja`` the tail is one power law N(>m) = Kn m^(qa/3) - C of the mass m (qa = q2 below
    the turnover u_t, or qa = q for a pure power law, q >= q2, below the largest fragment's
    bin): the number in bin j is Kn (E_j - E_j+1) and the mass Km (F_j+1 - F_j), with
    E_j = m_j^(qa/3), F_j = m_j^((qa+3)/3) at the mass edges m_j (ja = -1: no such bins; see
    :func:`edge_powers`). ``tot`` is the tail's mass [units of M_lf] and C its normalisation,
    ``lost`` the mass [units of M_lf] a tail capped at ``c_max`` cannot hold (see
    :func:`_tail_shape`), or that an ``edge_turnover`` (:func:`_edge_turnover`) leaves out.
    """
    R = Mrest / Mlf
    C, w, ut, q, lost = _tail_shape(R, q, q2, c_max)
    r3 = np.cbrt(medges[1] / medges[0])
    u = np.cbrt(medges[lf_bin] / Mlf)
    if edge_turnover:
        w, ut, lost_e = _edge_turnover(R, C, w, ut, q, q2, u, r3)
        lost += lost_e
    a_q = -q / (q + 3.0)
    b_q = -q2 / (q2 + 3.0)
    tot = _mass_above(0.0, C, q, q2, w, ut)
    above_t = u >= ut
    nt = C * np.exp(q * np.log(ut)) if ut > 0.0 else 0.0
    if above_t:
        uq = np.exp(q * np.log(u))
        step = np.exp(-q * np.log(r3))
    else:
        uq = np.exp(q2 * (np.log(u) - np.log(ut)))
        step = np.exp(-q2 * np.log(r3))
    n_prev = 0.0
    phi_prev = 0.0
    ja = -1
    jf = lf_bin + 1
    for j in range(lf_bin, -1, -1):
        x = lf_bin - j
        if j < lf_bin:
            u_up = u
            u = u / r3
            if above_t and u < ut:                 # crossed the turnover
                above_t = False
                uq = np.exp(q2 * (np.log(u) - np.log(ut)))
                step = np.exp(-q2 * np.log(r3))
            else:
                uq *= step
            if ja < 0 and u_up < ut:
                ja = j
        u3 = medges[j] / Mlf
        if above_t:
            c = C * (uq - 1.0)
            phic = C * a_q * (1.0 - uq * u3)
        else:
            c = nt * uq - C
            phic = C * (a_q * (1.0 - w) + b_q * w * (1.0 - uq * u3 / (ut * ut * ut)))
        cc[x] = c
        cp[x] = phic
        if c < integer_below:
            jf = j
        fd[x] = NO_GROUP
        fdn[x] = 0.0
        fdm[x] = 0.0
        n_int = np.floor(c)
        if n_int > n_prev:
            u_cut = _inverse_count(n_int, C, q, q2, ut)
            if u_cut < u:
                u_cut = u
            phi = _mass_above(u_cut, C, q, q2, w, ut)
            dn = n_int - n_prev
            dm = (phi - phi_prev) * Mlf
            if dn > 0.0 and dm > 0.0:
                fd[x] = _bin_of_mass(dm / dn, medges, j)
                fdn[x] = dn
                fdm[x] = dm
            else:
                fd[x] = -1
                fdm[x] = max(dm, 0.0)
            n_prev = n_int
            phi_prev = phi
        fn[x] = n_prev
        fp[x] = phi_prev
    Kn = 0.0
    Km = 0.0
    qa = q2
    if ut <= 0.0 and lf_bin > 0:            # pure power law: N(>u) = C u^q from D_lf down
        ja = lf_bin - 1
        qa = q
        Kn = C * np.exp(-q / 3.0 * np.log(Mlf))
        Km = Mlf * C * a_q * np.exp(-(q + 3.0) / 3.0 * np.log(Mlf))
    elif ja >= 0:
        s3 = Mlf * ut * ut * ut
        Kn = nt * np.exp(-q2 / 3.0 * np.log(s3))
        Km = Mlf * C * b_q * w * np.exp(-(q2 + 3.0) / 3.0 * np.log(s3))
    jlo = 0 if ja < 0 else min(ja + 1, jf)
    return jlo, ja, C, tot, Kn, Km, qa, lost


@njit(cache=True)
def _tail_buffers(n):
    """Scratch arrays (cc, cp, fn, fp, fdn, fdm, fd) of length ``n`` for :func:`_tail_tables`."""
    return (np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
            np.empty(n, np.int64))


@njit(cache=True, inline="always")
def _put(count, wm, dn, dm, medges, j, gain_n, gain_m):
    """Add ``count`` groups of dn bodies of mass dm (mass weight ``wm``) to the bin holding their
    mean mass (search from bin j); returns the mass that falls below the grid."""
    if dn > 0.0 and dm > 0.0:
        b = _bin_of_mass(dm / dn, medges, j)
        if b < 0:
            return wm * dm
        gain_n[b] += count * dn
        gain_m[b] += wm * dm
        return 0.0
    return wm * max(dm, 0.0)


@njit(cache=True, inline="always")
def _place_tail(count, wm, Mlf, lf, jlo, ja, C, tot, Kn, Km, o, tab, medges, E, F, g, integer_below, gain_n, gain_m,
                amp_n, amp_m):
    """Add the tails of ``count`` identical collisions (the tables of :func:`_tail_tables`, packed
    by :func:`_pack_tables` into ``tab`` from row ``o``; masses weighted by ``wm``, numbers by
    ``count``) to ``gain_n``/``gain_m``; returns the mass below the grid.

    Where the number of bodies the ``count`` events put into the bins so far is below
    ``integer_below`` (per event: integer_below/count; the Boulder code's 1e4) the floored walk
    applies: whole bodies per event, each group with the exact mass of the power law between
    its cut diameters. From the first bin past that threshold the continuous tail applies
    (that bin takes what the floored walk left above its lower edge). Bins j <= ``ja`` of the
    continuous tail are not walked: the amplitudes Kn, Km of its power law (exponent class
    ``g``: rows ``E[g]``, ``F[g]``) are added to ``amp_n[g, j]``, ``amp_m[g, j]`` of the first such
    bin, and :func:`_expand_amplitudes` turns the sums of all collisions into bins at once
    (telescoping: exact to rounding).
    """
    thr = integer_below / count
    below = 0.0
    n_prev = 0.0
    p_prev = 0.0
    j = lf
    x = o
    while j >= jlo and tab[x, 0] < thr:
        d = int(tab[x, 6])
        if d >= 0:
            gain_n[d] += count * tab[x, 4]
            gain_m[d] += wm * tab[x, 5]
        elif d == -1:
            below += wm * tab[x, 5]
        j -= 1
        x += 1
    if x > o:                               # the state of the floored walk after its last bin
        n_prev = tab[x - 1, 2]
        p_prev = tab[x - 1, 3]
    if j < 0:
        return below + wm * (tot - p_prev) * Mlf
    if j >= jlo:
        cj = tab[o + lf - j, 0]
        pj = tab[o + lf - j, 1]
    else:                                   # past the tables: the tail's power law
        cj = Kn * E[g, j] - C
        pj = tot - Km * F[g, j] / Mlf
    below += _put(count, wm, cj - n_prev, (pj - p_prev) * Mlf, medges, j, gain_n, gain_m)
    n_prev = cj
    p_prev = pj
    j -= 1
    while j >= jlo and j > ja:
        x = o + lf - j
        below += _put(count, wm, tab[x, 0] - n_prev, (tab[x, 1] - p_prev) * Mlf, medges, j, gain_n, gain_m)
        n_prev = tab[x, 0]
        p_prev = tab[x, 1]
        j -= 1
    if j >= 0:
        amp_n[g, j] += count * Kn
        amp_m[g, j] += wm * Km
        return below + wm * Km * F[g, 0]
    return below + wm * (tot - p_prev) * Mlf


@njit(cache=True)
def _pack_tables(cc, cp, fn, fp, fdn, fdm, fd, length, tab, o):
    """Rows o ... o + length - 1 of ``tab``: (cc, cp, fn, fp, fdn, fdm, fd) of :func:`_tail_tables`
    per bin, one row per bin so that a walk reads one contiguous block."""
    for x in range(length):
        tab[o + x, 0] = cc[x]
        tab[o + x, 1] = cp[x]
        tab[o + x, 2] = fn[x]
        tab[o + x, 3] = fp[x]
        tab[o + x, 4] = fdn[x]
        tab[o + x, 5] = fdm[x]
        tab[o + x, 6] = fd[x]


@njit(cache=True)
def _expand_amplitudes(amp_n, amp_m, E, F, gain_n, gain_m):
    """Bins of the pure q2 tails started by :func:`_place_tail`: a tail started at bin s fills
    every bin j <= s with Kn (E_j - E_j+1) bodies of mass Km (F_j+1 - F_j) (running sums from
    the top)."""
    run_n = 0.0
    run_m = 0.0
    for j in range(amp_n.size - 1, -1, -1):
        run_n += amp_n[j]
        run_m += amp_m[j]
        if run_n > 0.0:
            gain_n[j] += run_n * (E[j] - E[j + 1])
            gain_m[j] += run_m * (F[j + 1] - F[j])


def edge_powers(medges, qa):
    """E_j = m_j^(qa/3) and F_j = m_j^((qa+3)/3) at the mass edges (see :func:`_tail_tables`)."""
    medges = np.asarray(medges, dtype=np.float64)
    return (np.ascontiguousarray(np.exp(qa / 3.0 * np.log(medges))),
            np.ascontiguousarray(np.exp((qa + 3.0) / 3.0 * np.log(medges))))


@njit(cache=True)
def _event(Mt, mp, flr, flf, q, q2, medges, k_target, integer_below, c_max, edge_turnover, count, gain_n, gain_m):
    """Fragments of ``count`` identical collisions added to ``gain_n``/``gain_m`` (per bin), the
    reference path of :func:`fragment_bins` (the time loop precomputes the same tables once per
    pair of bins and calls :func:`_place_tail` itself).

    If the largest remnant stays in the target's own bin ``k_target`` (see :func:`_lr_stays`),
    the bin keeps its body and gains the net mass m_p - M_ej (``stays`` True); otherwise the
    remnant is added as a body to its bin. Returns (M_lr, lr_bin, M_lf, below, stays) of one
    event: lr_bin -2 if there is no remnant, -1 if it lies below the smallest bin; ``below`` is
    the mass of one event below the smallest bin (with the ejecta a tail capped at ``c_max``
    cannot hold, see :func:`_tail_shape`).
    """
    Mlr, Mlf, Mej = _remnant(Mt, mp, flr, flf)
    Mrest = Mej - Mlf
    if Mrest < 0.0:
        Mrest = 0.0
    below = 0.0
    lr_bin = -2
    stays = False
    if Mlr > 0.0:
        if _lr_stays(Mlr, Mt, medges, k_target):
            stays = True
            lr_bin = k_target
            gain_m[lr_bin] += count * (mp - Mej)
        else:
            lr_bin = _bin_of_mass(Mlr, medges, k_target)
            if lr_bin < 0:
                below += Mlr
            else:
                gain_n[lr_bin] += count
                gain_m[lr_bin] += count * Mlr
    if Mlf <= 0.0:
        return Mlr, lr_bin, Mlf, below + Mrest, stays
    lf = _bin_of_mass(Mlf, medges, -1)
    if lf < 0:
        return Mlr, lr_bin, Mlf, below + Mlf + Mrest, stays
    gain_n[lf] += count
    gain_m[lf] += count * Mlf
    if Mrest <= 0.0:
        return Mlr, lr_bin, Mlf, below, stays
    m = lf + 1
    cc, cp, fn, fp, fdn, fdm, fd = _tail_buffers(m)
    jlo, ja, C, tot, Kn, Km, qa, lost = _tail_tables(Mlf, Mrest, q, q2, medges, lf, integer_below, c_max,
                                                     edge_turnover, cc, cp, fn, fp, fdn, fdm, fd)
    E = np.empty((1, medges.size))
    F = np.empty((1, medges.size))
    for j in range(medges.size):
        E[0, j] = np.exp(qa / 3.0 * np.log(medges[j]))
        F[0, j] = np.exp((qa + 3.0) / 3.0 * np.log(medges[j]))
    amp_n = np.zeros((1, gain_n.size))
    amp_m = np.zeros((1, gain_n.size))
    tab = np.empty((m, TABLE_COLUMNS))
    _pack_tables(cc, cp, fn, fp, fdn, fdm, fd, m, tab, 0)
    b = _place_tail(count, count, Mlf, lf, jlo, ja, C, tot, Kn, Km, 0, tab, medges, E, F, 0, integer_below, gain_n,
                    gain_m, amp_n, amp_m)
    _expand_amplitudes(amp_n[0], amp_m[0], E[0], F[0], gain_n, gain_m)
    return Mlr, lr_bin, Mlf, below + b / count + lost * Mlf, stays


@dataclass(frozen=True)
class Outcome:
    """One collision's fragments in the bins of the target's population.

    ``number``/``mass`` per bin [kg]; ``M_lr`` and ``lr_bin`` (-2: no remnant, -1: below the
    grid); ``M_lf``; ``below`` [kg], the mass below the smallest bin; ``M_tot`` [kg];
    ``budget_error`` = (M_lr-or-0 in bins + sum(mass) + below - M_tot) / M_tot counted without
    double booking; ``C``, ``turnover`` (u_t = D_t/D_lf) of the tail.
    """

    number: np.ndarray
    mass: np.ndarray
    M_lr: float
    lr_bin: int
    M_lf: float
    below: float
    M_tot: float
    q: float
    C: float
    turnover: float

    @property
    def budget_error(self) -> float:
        return float((self.mass.sum() + self.below - self.M_tot) / self.M_tot)


def fragment_bins(M_target, m_projectile, f_lr, f_lf, q, mass_edges, *, small_slope=DEFAULT_SMALL_SLOPE,
                  integer_below=INTEGER_BELOW, normalisation="mass", turnover="exact") -> Outcome:
    """Place one collision's outcome (mass fractions ``f_lr``, ``f_lf`` of M_tot and cumulative
    slope ``q``) into bins with mass edges ``mass_edges`` [kg] (n + 1, increasing).
    ``normalisation``: one of :data:`TAIL_NORMALISATIONS`; ``turnover``: one of
    :data:`TAIL_TURNOVERS` (see there). ``turnover`` of the result is the exact u_t."""
    M_target, m_projectile = float(M_target), float(m_projectile)
    if not (M_target > 0 and m_projectile >= 0 and np.isfinite(M_target + m_projectile)):
        raise ValueError("M_target must be > 0 kg and m_projectile >= 0 kg")
    for name, v in (("f_lr", f_lr), ("f_lf", f_lf)):
        if not (0.0 <= float(v) <= 1.0):
            raise ValueError(f"{name} must be in [0, 1], got {v!r}")
    if not np.isfinite(q):
        raise ValueError(f"q must be finite, got {q!r}")
    if not (-3.0 < small_slope < 0.0):
        raise ValueError(f"small_slope must be in (-3, 0) (a finite-mass tail), got {small_slope!r}")
    medges = np.ascontiguousarray(mass_edges, dtype=np.float64)
    if medges.ndim != 1 or medges.size < 2 or np.any(np.diff(medges) <= 0):
        raise ValueError("mass_edges must be a 1-D increasing array of at least 2 edges")
    c_max = tail_c_max(normalisation)
    edge = tail_edge_turnover(turnover)
    qc = float(np.clip(q, *Q_RANGE))
    n = medges.size - 1
    gn, gm = np.zeros(n), np.zeros(n)
    Mlr, lr_bin, Mlf, below, _ = _event(M_target, m_projectile, float(f_lr), float(f_lf), qc, float(small_slope),
                                        medges, -1, float(integer_below), c_max, edge, 1.0, gn, gm)
    Mtot = M_target + m_projectile
    Mej = Mtot - Mlr
    if Mlf > 0 and Mej - Mlf > 0:
        C, _, ut, _, _ = _tail_shape((Mej - Mlf) / Mlf, qc, float(small_slope), c_max)
    else:
        C, ut = 0.0, 0.0
    return Outcome(gn, gm, float(Mlr), int(lr_bin), float(Mlf), float(below), Mtot, qc, float(C), float(ut))
