r"""Diagnostics of an SPH state before the hand-off: where the impact energy went and whether
the ejecta can reaccumulate (issue "fragments that reaccumulate", docs/fragments.md).

Two views, both on a :class:`~sph.fragmentation.state.ParticleState` (ours, or a reference such as
OpenSPH's state of the same scene):

* :func:`energy_partition`: the impact energy E_imp = m_imp v_imp^2 / 2 split into the
  target's kinetic energy relative to its own centre of mass, the impactor's kinetic
  energy (lab frame), and the internal energies of both bodies; the target mass moving
  slower than the parent body's escape speed, and its median radial speed.
* :func:`neighbour_binding`: for every pair of hand-off spheres (Eq. 12) that touch, the
  relative speed over the pair's mutual escape speed sqrt(2 G (m_i + m_j) / (R_i + R_j)).
  Touching pairs with a ratio below 1 are the seeds of fragments: they merge at the
  hand-off and in the N-body phase. A state whose ejecta leave as single particles has
  almost no bound touching pair outside the largest remnant.

* :func:`binding_ratio`: the median relative speed of particle pairs at separations r over the
  escape speed of a sphere of diameter r, v_b(r) = r sqrt(2 pi G rho / 3): for a smooth
  velocity field of strain rate e it is e / sqrt(2 pi G rho / 3) at every r. Applied to the
  antipodal spall (``benchmarks/bench_fragments.py origins``) it decides whether the spall
  forms fragments (docs/fragments.md, Section 6.10).

And :func:`pairing`, the signature of the tensile instability: the fraction of particles whose
nearest neighbour is much closer than the lattice spacing of their volume.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from sph.handoff.bodies import G_SI, sphere_radius
from sph.fragmentation.state import IMPACTOR, TARGET


def energy_partition(state, v_imp: float, G: float = G_SI) -> dict:
    """Where the impact energy sits in ``state`` (module docstring); fractions of E_imp.

    Returns ``target_ke`` (target kinetic energy about its centre of mass), ``impactor_ke``
    (lab frame), ``target_u``, ``impactor_u``, ``total`` ((E_kin + U) / E_imp, 1 at contact
    when the target is at rest), ``slow_fraction`` (target mass moving slower than
    ``v_esc`` = sqrt(2 G M / R) relative to its centre of mass, M the total mass and R the
    radius of the target's particle volume), ``radial_speed_median`` [m/s] (target, about
    its centre of mass) and ``impactor_speed_median`` [m/s].
    """
    v_imp = float(v_imp)
    if not (math.isfinite(v_imp) and v_imp > 0.0):
        raise ValueError(f"v_imp must be a positive speed in m/s, got {v_imp!r}")
    tgt = state.body == TARGET
    imp = state.body == IMPACTOR
    if not tgt.any() or not imp.any():
        raise ValueError("state must hold target (body 0) and impactor (body 1) particles")
    m = state.m
    e_imp = 0.5 * m[imp].sum() * v_imp ** 2
    mt = m[tgt].sum()
    cm = (m[tgt, None] * state.x[tgt]).sum(0) / mt
    vcm = (m[tgt, None] * state.v[tgt]).sum(0) / mt
    dv = state.v[tgt] - vcm
    dx = state.x[tgt] - cm
    speed = np.linalg.norm(dv, axis=1)
    r = np.linalg.norm(dx, axis=1)
    vr = np.einsum("ij,ij->i", dv, dx) / np.maximum(r, 1e-300)
    volume = (m[tgt] / state.rho[tgt]).sum()
    radius = (3.0 * volume / (4.0 * math.pi)) ** (1.0 / 3.0)
    v_esc = math.sqrt(2.0 * G * m.sum() / radius)
    ke = 0.5 * (m * np.einsum("ij,ij->i", state.v, state.v))
    return {
        "target_ke": float(0.5 * (m[tgt] * speed ** 2).sum() / e_imp),
        "impactor_ke": float(ke[imp].sum() / e_imp),
        "target_u": float((m[tgt] * state.u[tgt]).sum() / e_imp),
        "impactor_u": float((m[imp] * state.u[imp]).sum() / e_imp),
        "total": float((ke.sum() + (m * state.u).sum()) / e_imp),
        "slow_fraction": float(m[tgt][speed < v_esc].sum() / mt),
        "v_esc": v_esc,
        "radial_speed_median": float(np.median(vr)),
        "impactor_speed_median": float(np.median(np.linalg.norm(state.v[imp], axis=1))),
    }


def touching_pairs(state, idx=None, G: float = G_SI):
    """(i, j, v_rel / v_esc) of the touching hand-off spheres (Eq. 12) among particles ``idx``
    (all when None): a pair touches when its distance is below R_i + R_j, and v_esc =
    sqrt(2 G (m_i + m_j) / (R_i + R_j)) is its mutual escape speed."""
    r = sphere_radius(state.m, state.rho)
    idx = np.arange(state.n) if idx is None else np.asarray(idx)
    pairs = cKDTree(state.x[idx]).query_pairs(2.0 * float(r[idx].max()), output_type="ndarray")
    i, j = idx[pairs[:, 0]], idx[pairs[:, 1]]
    touch = np.linalg.norm(state.x[i] - state.x[j], axis=1) < r[i] + r[j]
    i, j = i[touch], j[touch]
    vrel = np.linalg.norm(state.v[i] - state.v[j], axis=1)
    return i, j, vrel / np.sqrt(2.0 * G * (state.m[i] + state.m[j]) / (r[i] + r[j]))


def neighbour_binding(state, G: float = G_SI, exclude_largest: float = 0.0) -> dict:
    """Relative speeds of touching hand-off spheres against their mutual escape speed.

    Spheres have R = (3 m / 4 pi rho)^(1/3) (Eq. 12); a pair touches when its distance is
    below R_i + R_j. ``exclude_largest`` [m/s] > 0 leaves out the particles slower than that
    relative to the mass-weighted median velocity (the slow core that becomes the largest
    remnant), so that the statistic describes the ejecta.

    Returns ``pairs`` (touching pairs counted), ``bound_fraction`` (share with v_rel < v_esc),
    ``ratio_median`` and ``ratio_q25`` (quantiles of v_rel / v_esc) and ``bound_per_particle``
    (bound touching pairs per particle considered).
    """
    keep = np.ones(state.n, dtype=bool)
    if exclude_largest > 0.0:
        w = state.m / state.m.sum()
        vmed = np.array([_weighted_median(state.v[:, c], w) for c in range(3)])
        keep = np.linalg.norm(state.v - vmed, axis=1) >= exclude_largest
    idx = np.flatnonzero(keep)
    if idx.size < 2:
        return {"pairs": 0, "bound_fraction": float("nan"), "ratio_median": float("nan"),
                "ratio_q25": float("nan"), "bound_per_particle": 0.0, "particles": int(idx.size)}
    _, _, ratio = touching_pairs(state, idx, G)
    n = int(ratio.size)
    if n == 0:
        return {"pairs": 0, "bound_fraction": 0.0, "ratio_median": float("nan"),
                "ratio_q25": float("nan"), "bound_per_particle": 0.0, "particles": int(idx.size)}
    bound = int((ratio < 1.0).sum())
    return {"pairs": n, "bound_fraction": bound / n, "ratio_median": float(np.median(ratio)),
            "ratio_q25": float(np.quantile(ratio, 0.25)),
            "bound_per_particle": bound / idx.size, "particles": int(idx.size)}


#: Separation bins [m] of :func:`binding_ratio`.
SEPARATION_BINS = ((150.0, 250.0), (250.0, 400.0), (400.0, 630.0), (630.0, 1000.0),
                   (1000.0, 1600.0), (1600.0, 2500.0))


def median_relative_speed(x, v, bins, n_sample: int = 1000, min_pairs: int = 1,
                          seed: int = 0) -> np.ndarray:
    """Median |v_i - v_j| [m/s] of the pairs whose separation lies in each bin [lo, hi) [m].

    Pairs from ``n_sample`` particles drawn with ``seed`` to all others; NaN in a bin with fewer
    than ``min_pairs`` pairs. ``x``, ``v``: (N, 3) positions [m] and velocities [m/s].
    """
    x, v = np.asarray(x, float), np.asarray(v, float)
    sel = np.random.default_rng(seed).choice(len(x), min(len(x), n_sample), replace=False)
    tree = cKDTree(x)
    r_max = max(hi for _, hi in bins)
    dv, r = [], []
    for a in sel:
        js = np.asarray(tree.query_ball_point(x[a], r_max), dtype=np.int64)
        dv.append(np.linalg.norm(v[js] - v[a], axis=1))
        r.append(np.linalg.norm(x[js] - x[a], axis=1))
    dv, r = np.concatenate(dv), np.concatenate(r)
    out = np.full(len(bins), np.nan)
    for b, (lo, hi) in enumerate(bins):
        keep = (r >= lo) & (r < hi)
        if keep.sum() >= max(min_pairs, 1):
            out[b] = np.median(dv[keep])
    return out


def binding_ratio(x, v, rho: float = 2700.0, bins=SEPARATION_BINS, n_sample: int = 1000,
                  min_pairs: int = 100, seed: int = 0, G: float = G_SI) -> np.ndarray:
    """:func:`median_relative_speed` in each separation bin [lo, hi) [m] over the escape speed
    of a sphere of diameter r = sqrt(lo hi) and density ``rho``, v_b(r) = r sqrt(2 pi G rho / 3).
    A region of size r whose ratio is below about 1 can stay bound. NaN in a bin with fewer
    than ``min_pairs`` pairs.
    """
    k = math.sqrt(2.0 * math.pi * G * rho / 3.0)
    med = median_relative_speed(x, v, bins, n_sample=n_sample, min_pairs=min_pairs, seed=seed)
    return med / np.array([k * math.sqrt(lo * hi) for lo, hi in bins])


def pairing(state, threshold: float = 0.5) -> dict:
    """Particles clumped into pairs (the tensile instability, :mod:`sph.fragmentation.artificial_stress`).

    A particle is paired when its nearest neighbour is closer than ``threshold`` times its
    lattice spacing a_i = (sqrt(2) m_i / rho_i)^(1/3) (the HCP spacing of its volume: a perfect
    lattice has nearest neighbours at exactly a_i, whatever its strain). Returns ``fraction``
    (paired particles / all), ``min_ratio`` and ``p05_ratio`` (smallest and 5th-percentile
    nearest-neighbour distance over a_i) and ``paired`` (their count).
    """
    if not 0.0 < threshold <= 1.0:
        raise ValueError(f"threshold must be in (0, 1], got {threshold!r}")
    if state.n < 2:
        raise ValueError("pairing needs at least 2 particles")
    dist, _ = cKDTree(state.x).query(state.x, k=2)
    ratio = dist[:, 1] / np.cbrt(math.sqrt(2.0) * state.m / state.rho)
    paired = int(np.count_nonzero(ratio < threshold))
    return {"fraction": paired / state.n, "paired": paired, "min_ratio": float(ratio.min()),
            "p05_ratio": float(np.quantile(ratio, 0.05))}


def _weighted_median(values, weights):
    order = np.argsort(values)
    c = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(c, 0.5 * c[-1])])
