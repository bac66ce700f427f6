"""Contact rules: which overlapping spheres merge, at the hand-off and in the N-body phase.

Defined in :func:`contact_pairs` (see :mod:`sph.handoff.spheres` for why the default is
"mutual"); :func:`merge_contacts` merges the connected components of the contact graph
until no pair the rule merges is left in contact.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from sph.handoff.bodies import G_SI, Bodies

#: Contact rules: which overlapping pairs merge (at the hand-off and in the N-body phase).
CONTACT_RULES = ("bound", "overlap", "mutual", "approaching")
#: Their codes in the numba kernels (here and in :mod:`sph.reaccumulation.exemptions`).
RULE_CODES = {"overlap": 0, "bound": 1, "mutual": 2, "approaching": 3}


# ---------------------------------------------------------------------------------------------
# Contact graph and one-pass merging (numba)


@njit(cache=True)
def _find(parent, i):
    root = i
    while parent[root] != root:
        root = parent[root]
    while parent[i] != root:  # path compression
        nxt = parent[i]
        parent[i] = root
        i = nxt
    return root


@njit(cache=True)
def _contact_edges(x, v, m, r, big_radius, rule, G, active):
    """Contact pairs (i < j) as two index arrays: overlapping (|x_i - x_j| < r_i + r_j) and
    in contact under ``rule`` (:func:`_in_contact`), among the pairs with at least one
    ``active`` body (the others are known not to touch).

    Bodies with r <= big_radius go through a cell list (cells 2 max(r_small) wide, looked up
    by binary search in the sorted cell keys, so a sparse cloud costs no memory); the few
    bodies above it are tested against all others.
    """
    n = x.shape[0]
    small = np.empty(n, np.int64)
    big = np.empty(n, np.int64)
    ns = 0
    nb = 0
    rmax = 0.0
    for i in range(n):
        if r[i] <= big_radius:
            small[ns] = i
            ns += 1
            if r[i] > rmax:
                rmax = r[i]
        else:
            big[nb] = i
            nb += 1
    small = small[:ns]
    big = big[:nb]
    lo = np.empty(3)
    hi = np.empty(3)
    for d in range(3):
        lo[d] = np.inf
        hi[d] = -np.inf
    for k in range(ns):
        for d in range(3):
            lo[d] = min(lo[d], x[small[k], d])
            hi[d] = max(hi[d], x[small[k], d])
    cell = 2.0 * rmax if rmax > 0 else 1.0
    dims = np.empty(3, np.int64)
    for d in range(3):
        dims[d] = int((hi[d] - lo[d]) / cell) + 3 if ns > 0 else 1
    if float(dims[0]) * float(dims[1]) * float(dims[2]) > 4.0e18:
        raise ValueError("contact search: the cloud spans too many cells (bodies too far apart for their size)")
    ci = np.empty((ns, 3), np.int64)
    keys = np.empty(ns, np.int64)
    for k in range(ns):
        i = small[k]
        for d in range(3):
            ci[k, d] = int((x[i, d] - lo[d]) / cell) + 1
        keys[k] = (ci[k, 0] * dims[1] + ci[k, 1]) * dims[2] + ci[k, 2]
    order = np.argsort(keys)
    skeys = keys[order]

    # pass 1 counts each body's pairs, pass 2 writes them (each body writes only its own rows)
    count = np.zeros(ns + nb, np.int64)
    dummy = np.empty(0, np.int64)
    _pair_pass(x, v, m, r, small, big, ci, dims, skeys, order, big_radius, rule, G, active, False, count, dummy,
               dummy, dummy)
    offs = np.zeros(ns + nb + 1, np.int64)
    for k in range(ns + nb):
        offs[k + 1] = offs[k] + count[k]
    ei = np.empty(offs[-1], np.int64)
    ej = np.empty(offs[-1], np.int64)
    _pair_pass(x, v, m, r, small, big, ci, dims, skeys, order, big_radius, rule, G, active, True, count, offs, ei, ej)
    return ei, ej


@njit(cache=True)
def _in_contact(x, v, m, r, i, j, rule, G):
    """Overlap, and for rule 1 ("bound") approaching or bound, dv.dx <= 0 or
    |dv|^2 |dx| <= 2 G (m_i + m_j); for rule 2 ("mutual") bound; for rule 3 ("approaching")
    dv.dx <= 0; rule 0 ("overlap") nothing more."""
    dx = x[i, 0] - x[j, 0]
    dy = x[i, 1] - x[j, 1]
    dz = x[i, 2] - x[j, 2]
    rs = r[i] + r[j]
    d2 = dx * dx + dy * dy + dz * dz
    if d2 >= rs * rs:
        return False
    if rule == 0:
        return True
    ux = v[i, 0] - v[j, 0]
    uy = v[i, 1] - v[j, 1]
    uz = v[i, 2] - v[j, 2]
    if rule == 3:
        return ux * dx + uy * dy + uz * dz <= 0.0
    if rule == 1 and ux * dx + uy * dy + uz * dz <= 0.0:
        return True
    return (ux * ux + uy * uy + uz * uz) * math.sqrt(d2) <= 2.0 * G * (m[i] + m[j])


@njit(cache=True, parallel=True)
def _pair_pass(x, v, m, r, small, big, ci, dims, skeys, order, big_radius, rule, G, active, fill, count, offs,
               ei, ej):
    """Each pair once: an active small body tests its cell neighbours (an active neighbour only
    if of higher index); a big body tests everything if active, else the active small bodies."""
    n = x.shape[0]
    ns = small.shape[0]
    nb = big.shape[0]
    for k in prange(ns):
        i = small[k]
        c = 0
        if not active[i]:
            if not fill:
                count[k] = 0
            continue
        for a in range(-1, 2):
            for b in range(-1, 2):
                for e in range(-1, 2):
                    key = ((ci[k, 0] + a) * dims[1] + ci[k, 1] + b) * dims[2] + ci[k, 2] + e
                    s = np.searchsorted(skeys, key)
                    while s < ns and skeys[s] == key:
                        j = small[order[s]]
                        s += 1
                        if j == i or (active[j] and j < i):
                            continue
                        if _in_contact(x, v, m, r, i, j, rule, G):
                            if fill:
                                ei[offs[k] + c] = min(i, j)
                                ej[offs[k] + c] = max(i, j)
                            c += 1
        if not fill:
            count[k] = c
    for kb in prange(nb):
        i = big[kb]
        c = 0
        for j in range(n):
            if j == i:
                continue
            if active[i]:
                if r[j] > big_radius and j < i and active[j]:
                    continue  # that active big body tests this pair
            elif not active[j] or r[j] > big_radius:
                continue  # an inactive pair, or an active big body's business
            if _in_contact(x, v, m, r, i, j, rule, G):
                if fill:
                    ei[offs[ns + kb] + c] = min(i, j)
                    ej[offs[ns + kb] + c] = max(i, j)
                c += 1
        if not fill:
            count[ns + kb] = c


@njit(cache=True)
def _components(n, ei, ej):
    """Connected components of the graph with edges (ei, ej): label in 0..n_groups-1, numbered
    in order of each component's smallest member."""
    parent = np.arange(n)
    for k in range(ei.shape[0]):
        a = _find(parent, ei[k])
        b = _find(parent, ej[k])
        if a != b:
            if a < b:
                parent[b] = a
            else:
                parent[a] = b
    label = np.full(n, -1, np.int64)
    ng = 0
    for i in range(n):
        root = _find(parent, i)
        if label[root] < 0:
            label[root] = ng
            ng += 1
        label[i] = label[root]
    return label, ng


@njit(cache=True)
def _merge_groups(label, ng, x, v, m, r):
    """Perfect merging of each group: summed mass, centre-of-mass position and velocity
    (momentum conserved), summed volume."""
    M = np.zeros(ng)
    X = np.zeros((ng, 3))
    V = np.zeros((ng, 3))
    R3 = np.zeros(ng)
    for i in range(label.shape[0]):
        g = label[i]
        M[g] += m[i]
        R3[g] += r[i] ** 3
        for d in range(3):
            X[g, d] += m[i] * x[i, d]
            V[g, d] += m[i] * v[i, d]
    for g in range(ng):
        for d in range(3):
            X[g, d] /= M[g]
            V[g, d] /= M[g]
    return X, V, M, np.cbrt(R3)


def contact_pairs(bodies: Bodies, rule: str = "mutual", G: float = G_SI, *,
                  active=None) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (i < j) of ``bodies`` in contact under ``rule``, found with a cell list;
    with ``active`` (bool per body) only the pairs with at least one active body.

    ``"overlap"``: every overlapping pair (what REBOUND's linetree search and its built-in
    merging do with an overlapping start). ``"bound"``: overlapping pairs that approach
    (dv.dx <= 0) or are bound to each other (|dv| below their mutual escape speed
    sqrt(2 G (m_i + m_j) / |dx|)); overlapping pairs that separate faster are left to fly
    apart, as perfect merging on collision (pkdgrav's rule) would. ``"mutual"``: only pairs
    bound to each other; overlapping pairs moving faster than their mutual escape speed, in
    any direction, are left to the N-body phase (which lets them pass while they overlap),
    so the compression waves still running through a contiguous SPH body at hand-off do not
    glue it together. ``"approaching"``: overlapping pairs that approach (dv.dx <= 0), however
    fast; receding ones pass even when bound (pkdgrav: collisions are predicted for
    approaching pairs only).
    """
    if rule not in CONTACT_RULES:
        raise ValueError(f"contact rule must be one of {CONTACT_RULES}, got {rule!r}")
    if len(bodies) < 2:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    active = np.ones(len(bodies), np.bool_) if active is None else np.asarray(active, np.bool_)
    if active.shape != (len(bodies),):
        raise ValueError(f"active must hold one bool per body ({len(bodies)}), got shape {active.shape}")
    big = 4.0 * float(np.median(bodies.r))
    return _contact_edges(bodies.x, bodies.v, bodies.m, bodies.r, big, RULE_CODES[rule], float(G), active)


def merge_contacts(bodies: Bodies, rule: str = "mutual", G: float = G_SI,
                   max_rounds: int = 1000) -> tuple[Bodies, np.ndarray, int]:
    """Resolve all contacts by perfect merging, in passes over the contact graph.

    Each pass merges every connected component of the contact graph (:func:`contact_pairs`
    with ``rule``) into one body (summed mass and volume, centre-of-mass position and
    velocity); the merged bodies are searched again, because a grown body may reach a
    neighbour, until no pair is in contact. Later passes test only the pairs with a merged
    body (two unchanged bodies were already found apart).

    Returns (merged bodies, label, number of passes that merged something), where
    ``label[i]`` is the index of the merged body that input body i ended in.
    """
    label = np.arange(len(bodies), dtype=np.int64)
    current = bodies
    active = None  # all bodies at first; then those whose contacts are not known yet
    rounds = 0
    while rounds < max_rounds:
        ei, ej = contact_pairs(current, rule, G, active=active)
        if ei.size == 0:
            return current, label, rounds
        lab, ng = _components(len(current), ei, ej)
        X, V, M, R = _merge_groups(lab, ng, current.x, current.v, current.m, current.r)
        current = Bodies(X, V, M, R)
        label = lab[label]
        active = np.bincount(lab, minlength=ng) > 1  # only merged bodies can touch anew
        rounds += 1
    raise RuntimeError(f"contact merging did not converge in {max_rounds} passes")
