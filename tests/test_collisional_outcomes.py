"""One collision's fragments: the exact mass budget, the tail's closed-form normalisation,
whole bodies where few, and the placement of remnant and largest fragment."""
import numpy as np
import pytest

import fits
from collisional.bins import Grid
from collisional.outcomes import _mass_above, _tail_shape, fragment_bins


@pytest.fixture(scope="module")
def edges():
    return Grid.logarithmic(1.0, mass_ratio=1.5, n_bins=112).mass_edges(3000.0)


@pytest.mark.parametrize("turnover", ["exact", "bin_edge"])
@pytest.mark.parametrize("name", ["morbidelli2009", "sevecek2017"])
def test_mass_budget_closes_per_event_to_1e_12(edges, name, turnover):
    """M_lr + sum(bins) + below = M_target + m_projectile for cratering and catastrophic events;
    ``below`` is the closed-form mass under the smallest edge, not a remainder (with either
    turnover: the ejecta a bin-edge turnover leaves out are below the grid too)."""
    rel = fits.relations.get(name)
    rng = np.random.default_rng(3)
    worst, kinds = 0.0, set()
    for _ in range(400):
        k = rng.integers(3, 110)
        Mt = np.exp(rng.uniform(np.log(edges[k]), np.log(edges[k + 1])))
        mp = Mt * 10 ** rng.uniform(-12, 0)
        x = 10 ** rng.uniform(-4, 2)
        v = rng.uniform(3e3, 7e3)
        flr, flf, q = (float(f(x, v)) for f in (rel.largest_remnant, rel.largest_fragment, rel.slope))
        o = fragment_bins(Mt, mp, flr, flf, q, edges, turnover=turnover)
        worst = max(worst, abs(o.budget_error))
        kinds.add("cratering" if flr > 0.5 else "catastrophic")
        nz = o.number > 0
        idx = np.flatnonzero(nz)
        mean = o.mass[nz] / o.number[nz]
        assert np.all(mean >= edges[idx] * (1 - 1e-12)) and np.all(mean < edges[idx + 1] * (1 + 1e-12))
    assert kinds == {"cratering", "catastrophic"}
    assert worst < 1e-12


@pytest.mark.parametrize("q", [-9.5, -3.9, -3.0, -2.9, -2.7, -2.2])
@pytest.mark.parametrize("R", [0.5, 4.9, 5.0, 20.0, 300.0])
def test_tail_shape_holds_exactly_the_remaining_mass(q, R):
    C, w, ut, qq, lost = _tail_shape(R, q, -2.5, np.inf)
    assert lost == 0.0
    assert _mass_above(0.0, C, qq, -2.5, w, ut) == pytest.approx(R, rel=1e-12)
    assert 0.0 <= ut <= 1.0 and C > 0
    # C = 1 (the largest fragment is the law's first body) whenever a turnover can close it
    a = -qq / (qq + 3)
    if q < -2.5 and 5.0 <= R and (q < -3 or R <= a):
        assert C == pytest.approx(1.0)


@pytest.mark.parametrize("q", [-2.8, -2.55, -2.0])
def test_largest_fragment_normalisation_keeps_one_body_at_d_lf(q):
    """A shallow tail (q > -3) whose q law from D_lf holds less than M_ej - M_lf: the default
    scales the law up (C > 1); "largest_fragment" keeps N(>D_lf) = 1 (the Boulder code's
    ucrm_partition) and books the rest below the grid, the budget still exact."""
    edges = Grid.logarithmic(100.0, mass_ratio=1.5, n_bins=60).mass_edges(3000.0)   # >= 100 m
    Mt = edges[50] * 1.2
    flr, flf = 0.3, 0.03                          # R = (1 - 0.3 - 0.03) / 0.03 = 22.3 > a
    a = -q / (q + 3)
    scaled = fragment_bins(Mt, 0.0, flr, flf, q, edges)
    capped = fragment_bins(Mt, 0.0, flr, flf, q, edges, normalisation="largest_fragment")
    R = (1 - flr - flf) / flf
    assert scaled.C == pytest.approx(R / a, rel=1e-12) and capped.C == 1.0
    for o in (scaled, capped):
        assert abs(o.budget_error) < 1e-12
    Mlf = flf * Mt
    u = np.cbrt(edges[0] / Mlf)                  # the grid's lowest edge in units of D_lf
    below_law = a * u ** (q + 3) * Mlf           # the law's own mass below the grid (C = 1)
    assert capped.below == pytest.approx((R - a) * Mlf + below_law, rel=1e-9)
    # remnant, largest fragment and u^q - 1 tail bodies above the lowest edge (counts past 1e4
    # are not floored)
    assert capped.number.sum() == pytest.approx(2 + u ** q - 1, rel=1e-6)
    assert scaled.number.sum() > capped.number.sum() * (R / a) * 0.9
    with pytest.raises(ValueError, match="normalisation"):
        fragment_bins(Mt, 0.0, flr, flf, q, edges, normalisation="boulder")


#: One cratering event through the Boulder code's ucrm_ejecta_mass and ucrm_partition
#: (github.com/miroslavbroz/boulder 6162461; test_flora bins at t = 0, mass ratio 1.5): a main-belt
#: body of 5.5642919e16 g (D = 3.284 km, its bin 61) hit by one of 5.0322191e9 g (14.7 m, bin 21):
#: M_lr/M_tot = 0.99941638, M_lf/M_tot = 1.9255676e-5, q = -6.1691 (Sevecek et al. 2017 at 5 km/s).
#: Its fragments (the remnant not counted), cumulative from the largest, down to the lower edges
#: of its bins 34, 31, 28, 25, 13 and 1, and its dust bin [g].
BOULDER_EVENT = dict(Mt=5.5642919e13, mp=5.0322191e6, flr=0.99941638, flf=1.9255676e-5, q=-6.1691,
                     bins=(34, 31, 28, 25, 13, 1), cumulative=(1, 13, 38, 108, 6319, 364486), dust_g=1.0889558e13)


def test_bin_edge_turnover_reproduces_the_boulder_partition():
    """The Boulder code turns a steep tail over to the Dohnanyi slope at the upper edge of the bin
    where the exact turnover lies, and puts the ejecta that law no longer holds into its dust bin:
    1.4x fewer small fragments than the exact turnover for this event. ``turnover="bin_edge"``
    reproduces its counts to 7 % (the rest: it floors every bin per event and counts the remnant in
    the Dohnanyi normalisation), ``"exact"`` does not."""
    ev = BOULDER_EVENT
    m = ev["Mt"] * 1.5 ** (np.arange(63) - 60.0)                # our bin j is its bin j + 1
    edges = np.concatenate((m / np.sqrt(1.5), [m[-1] * np.sqrt(1.5)]))
    ref = np.array(ev["cumulative"], float)
    got = {}
    for turnover in ("exact", "bin_edge"):
        o = fragment_bins(ev["Mt"], ev["mp"], ev["flr"], ev["flf"], ev["q"], edges,
                          normalisation="largest_fragment", turnover=turnover)
        assert o.lr_bin == 60 and abs(o.budget_error) < 1e-12
        n = o.number.copy()
        n[o.lr_bin] -= 1
        cum = np.cumsum(n[::-1])[::-1]
        got[turnover] = (np.array([cum[b - 1] for b in ev["bins"]]), o.below)
    cum, below = got["bin_edge"]
    assert np.all(np.abs(cum / ref - 1) < 0.07)
    assert below == pytest.approx(ev["dust_g"] * 1e-3, rel=0.1)
    cum, below = got["exact"]
    assert np.all(cum[2:] / ref[2:] > 1.35) and below < 0.3 * ev["dust_g"] * 1e-3
    with pytest.raises(ValueError, match="turnover"):
        fragment_bins(ev["Mt"], ev["mp"], ev["flr"], ev["flf"], ev["q"], edges, turnover="boulder")


def test_bin_edge_turnover_sits_on_a_grid_edge(edges):
    """With ``turnover="bin_edge"`` a steep tail follows its q law down to a grid edge at or above
    the exact turnover and the slope q2 below: per event, the continuous counts (many bodies: no
    flooring) above that edge are those of the exact tail, and below it q2 bins hold fewer."""
    Mt = edges[100] * 1.1
    flr, flf, q = 0.99, 1e-4, -6.0                # cratering: M_lf small, a steep q
    ex = fragment_bins(Mt, 0.0, flr, flf, q, edges, integer_below=0.0)
    be = fragment_bins(Mt, 0.0, flr, flf, q, edges, integer_below=0.0, turnover="bin_edge")
    Mlf = flf * Mt
    ue = np.cbrt(edges / Mlf)
    lf = int(np.searchsorted(edges, Mlf, side="right")) - 1
    j_t = int(np.flatnonzero(ue <= ex.turnover).max())   # lowest edge at or above u_t is j_t + 1
    assert j_t + 1 < lf
    assert np.allclose(be.number[j_t + 1: lf], ex.number[j_t + 1: lf], rtol=1e-9)
    r = be.number[: j_t + 1] / ex.number[: j_t + 1]
    assert np.all(r < 1.0) and np.allclose(r[:-1], r[0], rtol=1e-6)     # q2 below: a constant ratio
    assert be.below > ex.below and abs(be.budget_error) < 1e-12 and abs(ex.budget_error) < 1e-12


def test_remnant_and_largest_fragment_bins(edges):
    Mt, mp = edges[80] * 1.2, edges[80] * 1e-3
    o = fragment_bins(Mt, mp, 0.9, 0.01, -3.5, edges)
    Mtot = Mt + mp
    assert o.M_lr == pytest.approx(0.9 * Mtot, rel=1e-12) and edges[o.lr_bin] <= o.M_lr < edges[o.lr_bin + 1]
    lf = np.searchsorted(edges, 0.01 * Mtot, side="right") - 1
    assert o.number[lf] >= 1 and o.number[lf] == np.round(o.number[lf])
    cum = np.cumsum(o.number[::-1])[::-1]       # whole bodies while fewer than 1e4 so far
    few = cum < 1e4
    assert few.sum() > 3 and np.all(o.number[few] == np.round(o.number[few]))
    # supercatastrophic: M_lr <= M_lf means no remnant, everything is fragments
    o2 = fragment_bins(Mt, mp, 0.01, 0.02, -3.0, edges)
    assert o2.lr_bin == -2 and o2.M_lr == 0.0
    assert abs(o2.budget_error) < 1e-12


def test_fragments_below_the_grid_are_booked(edges):
    Mt = edges[2] * 1.1                      # a target near the smallest bin
    o = fragment_bins(Mt, Mt * 1e-6, 0.999, 1e-4, -6.0, edges)
    assert o.below > 0 and abs(o.budget_error) < 1e-12
    o = fragment_bins(edges[0] * 0.5, 1.0, 0.5, 0.1, -3.0, edges)   # everything below
    assert o.mass.sum() == 0 and o.below == pytest.approx(o.M_tot, rel=1e-14)


def test_bad_input_is_named(edges):
    with pytest.raises(ValueError, match="f_lr"):
        fragment_bins(1.0, 0.1, 1.5, 0.1, -3.0, edges)
    with pytest.raises(ValueError, match="M_target"):
        fragment_bins(-1.0, 0.1, 0.5, 0.1, -3.0, edges)


def _walked_event(Mt, mp, flr, flf, q, q2, medges, integer_below, count):
    """Reference: the fragments of ``count`` events walked bin by bin to the grid's end with the
    closed-form tail (the placement before the tail tables), as (numbers, masses, below)."""
    from collisional.outcomes import _bin_of_mass, _inverse_count, _remnant
    n = medges.size - 1
    gn, gm = np.zeros(n), np.zeros(n)
    Mlr, Mlf, Mej = _remnant(Mt, mp, flr, flf)
    Mrest, below = max(Mej - Mlf, 0.0), 0.0
    if Mlr > 0:
        b = _bin_of_mass(Mlr, medges, -1)
        if b < 0:
            below += Mlr
        else:
            gn[b] += count
            gm[b] += count * Mlr
    lf = _bin_of_mass(Mlf, medges, -1) if Mlf > 0 else -1
    if lf < 0:
        return gn, gm, below + (Mlf if Mlf > 0 else 0.0) + Mrest
    gn[lf] += count
    gm[lf] += count * Mlf
    if Mrest <= 0:
        return gn, gm, below
    C, w, ut, q, _ = _tail_shape(Mrest / Mlf, q, q2, np.inf)

    def cum(u):                                   # N(>u) - C and the mass above u [M_lf]
        if u >= ut:
            return C * (u ** q - 1.0)
        return C * ut ** q * (u / ut) ** q2 - C
    n_prev = phi_prev = 0.0
    for j in range(lf, -1, -1):
        u = (medges[j] / Mlf) ** (1 / 3)
        c = cum(u)
        if c < integer_below / count:
            n_int = np.floor(c)
            if n_int <= n_prev:
                continue
            phi = _mass_above(max(_inverse_count(n_int, C, q, q2, ut), u), C, q, q2, w, ut)
        else:
            n_int, phi = c, _mass_above(u, C, q, q2, w, ut)
        dn, dm = n_int - n_prev, (phi - phi_prev) * Mlf
        if dn > 0 and dm > 0:
            b = _bin_of_mass(dm / dn, medges, j)
            if b < 0:
                below += dm
            else:
                gn[b] += count * dn
                gm[b] += count * dm
        else:
            below += max(dm, 0.0)
        n_prev, phi_prev = n_int, phi
    return gn, gm, below + (_mass_above(0.0, C, q, q2, w, ut) - phi_prev) * Mlf


@pytest.mark.parametrize("name", ["morbidelli2009", "sevecek2017"])
def test_tail_tables_and_amplitudes_match_a_bin_by_bin_walk(edges, name):
    """The tables walked per count and the power-law amplitudes expanded at once place the same
    bodies and mass as walking every bin, for counts from 1 (whole bodies) to 1e12."""
    from collisional.outcomes import _event
    rel = fits.relations.get(name)
    rng = np.random.default_rng(7)
    for _ in range(150):
        k = rng.integers(0, 110)
        Mt = np.exp(rng.uniform(np.log(edges[k]), np.log(edges[k + 1])))
        mp = Mt * 10 ** rng.uniform(-12, 0)
        x = 10 ** rng.uniform(-4, 2)
        flr, flf, q = (float(f(x, 5e3)) for f in (rel.largest_remnant, rel.largest_fragment, rel.slope))
        q = float(np.clip(q, -20, -1))
        count = float(rng.choice([1, 3, 100, 1e4, 1e7, 1e12]))
        gn, gm = np.zeros(112), np.zeros(112)
        below = _event(Mt, mp, flr, flf, q, -2.5, edges, -1, 1e4, np.inf, False, count, gn, gm)[3] * count
        rn, rm, rb = _walked_event(Mt, mp, flr, flf, q, -2.5, edges, 1e4, count)
        tot = count * (Mt + mp)
        assert np.allclose(gn, rn, rtol=1e-9, atol=0) and np.max(np.abs(gm - rm)) < 1e-12 * tot
        assert abs(below - rb * count) < 1e-12 * tot


@pytest.mark.parametrize("normalisation,turnover", [("mass", "exact"), ("largest_fragment", "exact"),
                                                    ("mass", "bin_edge"), ("largest_fragment", "bin_edge")])
def test_fragment_pass_is_the_sum_of_per_pair_outcomes(normalisation, turnover):
    """One step's fragment pass over many pairs (precomputed outcomes, tails summed per exponent
    class) equals placing every realised pair's outcome on its own, and removes targets that
    leave and projectiles; with either tail normalisation (the capped tails' lost ejecta below
    the grid)."""
    from collisional.outcomes import tail_c_max, tail_edge_turnover
    from collisional.config import load_config
    from collisional.evolution import PURE_Q_STEP, Engine, _apply
    from collisional.outcomes import _event
    cfg = load_config({"run": {"t_end": "1 Myr"}, "grid": {"d_min": "1 m", "d_max": "30 km", "mass_ratio": 2.0},
                       "fragments": {"relation": "sevecek2017", "tail_normalisation": normalisation,
                                     "tail_turnover": turnover},
                       "population": [{"name": "belt", "density": 2500, "qstar": "benz_asphaug_1999",
                                       "initial": {"power_law": {"slope": -2.3, "number_at": 1e10,
                                                                 "diameter_at": "1 m", "d_max": "25 km"}}}]})
    e = Engine(cfg.spec)
    pt = e.outcomes()
    rng = np.random.default_rng(2)
    m = pt.tp.size
    counts = np.where(rng.random(m) < 0.3, np.floor(10 ** rng.uniform(0, 8, m)), 0.0)
    P, n = e.npop, e.n
    gain_n, gain_m, removed, eroded = (np.zeros((P, n)) for _ in range(4))
    below, tail_in = np.zeros(P), np.zeros(P)
    _apply(np.flatnonzero(counts), counts, np.zeros(m), np.zeros(m), pt.pf, pt.pi, pt.tab, e.medges, pt.E, pt.F, pt.cls_pop, 1e4,
           e.m_nominal, e.tail_mass, gain_n, gain_m, below, removed, tail_in, eroded)
    rn, rm, rb, rr = np.zeros((P, n)), np.zeros((P, n)), np.zeros(P), np.zeros((P, n))
    for i in np.flatnonzero(counts):
        t, k, g, c = pt.tp[i], pt.K[i], pt.G[i], counts[i]
        q = np.round(pt.q[i] / PURE_Q_STEP) * PURE_Q_STEP
        Mlr, lr, Mlf, b, stays = _event(pt.Mt[i], pt.mp[i], pt.flr[i], pt.flf[i], q, -2.5, e.medges[t], k, 1e4,
                                        tail_c_max(normalisation), tail_edge_turnover(turnover), c, rn[t], rm[t])
        rb[t] += c * b
        if not stays:
            rr[t, k] += c
        if g >= 0:
            rr[pt.pp[i], g] += c
    assert counts.sum() > 0 and np.array_equal(removed, rr)
    assert np.allclose(gain_n, rn, rtol=1e-9, atol=1e-9)
    scale = (counts * (pt.Mt + pt.mp)).sum()
    assert np.max(np.abs(gain_m - rm)) < 1e-12 * scale and abs(below - rb).max() < 1e-12 * scale
