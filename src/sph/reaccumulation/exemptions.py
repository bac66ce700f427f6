"""Which overlapping pairs pass in the reaccumulation: the exemption list (Section 2.3).

The paper's pkdgrav runs merge every contact; the hand-off (Section 2.2) leaves overlapping
pairs its contact rule lets pass (:func:`sph.handoff.contacts.contact_pairs`), and so does
the N-body phase.

Pairs that overlap at the start of the reaccumulation (unbound neighbours of a still
contiguous SPH body, which the hand-off's contact rule did not merge) are *exempt*: such a
pair passes through itself while the rule lets it (it is not bound to itself, and for rule
"bound" it separates) and leaves the exemption list for good once it has parted (two radius
sums apart and separating; an absorbed body's exemptions pass to the survivor).
Every other contact merges, so a body in an exempt pair still merges with a third body at
first contact. REBOUND would report each exempt pair at every step, one Python callback
each (measured: 95,000 callbacks, 0.8 s per step at N = 9,300; the first step of the real
N = 1e5 hand-off, 1.07 million callbacks, took 16 s). Each body therefore has a *collision
radius* (REBOUND's r) besides its true radius: before every step in which exempt pairs
exist, the collision radii of their bodies are shrunk just enough that the pair stays apart
during that one step. A shrunk body meets third bodies slightly later than its true radius
would (by the overlap of its exempt pair, about 10 % of the radius on a lattice); mergers
add true volumes. An earlier version shrank radii for a whole check interval and treated any
pair overlapping in true radii as passing, so bodies that came into true contact unseen
never merged: on the real N = 1e4 scene it gave M_lr/M_pb = 0.17 and 5,467 fragments,
against 0.43 and 1,762 with the exemption list (docs/performance.md).

The list is held by the run as id pairs (a, b) and their sorted :func:`_pair_key`; between
two updates, ``lineage`` maps a survivor id to the ids it absorbed (with itself), so that a
merger inherits its bodies' exemptions at once.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from sph.handoff.bodies import Bodies
from sph.handoff.contacts import RULE_CODES, contact_pairs


def _pair_key(a, b):
    """One integer per unordered pair of body ids (ids < 2^31)."""
    a = np.asarray(a, np.int64)
    b = np.asarray(b, np.int64)
    return np.minimum(a, b) << 31 | np.maximum(a, b)


@njit(cache=True)
def _exempt_pass(ia, ib, x, v, m, rt, G, rule, horizon, rc):
    """For exempt pairs (ia[k], ib[k]) (indices): whether each stays exempt (not yet parted:
    closer than two radius sums, or approaching), and for those the rule lets pass (rule 2,
    "mutual": unbound; 1, "bound": unbound and separating; 3, "approaching": separating) the
    collision radii ``rc`` cut so that the pair stays apart on straight lines during
    ``horizon`` seconds (module docstring)."""
    n = ia.shape[0]
    keep = np.empty(n, np.bool_)
    for k in range(n):
        i = ia[k]
        j = ib[k]
        dx = x[i, 0] - x[j, 0]
        dy = x[i, 1] - x[j, 1]
        dz = x[i, 2] - x[j, 2]
        ux = v[i, 0] - v[j, 0]
        uy = v[i, 1] - v[j, 1]
        uz = v[i, 2] - v[j, 2]
        d2 = dx * dx + dy * dy + dz * dz
        du = dx * ux + dy * uy + dz * uz
        rs = rt[i] + rt[j]
        keep[k] = d2 < 4.0 * rs * rs or du < 0.0
        if not keep[k]:
            continue
        u2 = ux * ux + uy * uy + uz * uz
        bound = rule != 3 and u2 * math.sqrt(d2) <= 2.0 * G * (m[i] + m[j])
        if bound or (rule != 2 and du <= 0.0):
            continue  # the rule merges it if it touches
        tau = min(max(-du / max(u2, 1e-300), 0.0), horizon)
        cx = dx + ux * tau
        cy = dy + uy * tau
        cz = dz + uz * tau
        share = 0.999 * math.sqrt(cx * cx + cy * cy + cz * cz) / rs
        if share * rt[i] < rc[i]:
            rc[i] = share * rt[i]
        if share * rt[j] < rc[j]:
            rc[j] = share * rt[j]
    return keep



def initial_exemptions(ids, x, v, m, rt, rule, G):
    """A new run's exemption list ((a, b), key) for bodies ids at x, v, m with true radii rt:
    the pairs overlapping now that the contact rule lets pass (:func:`contact_pairs` with
    "overlap" minus those with the rule). Empty for rule "overlap" or fewer than two bodies."""
    if rule == "overlap" or m.size < 2:
        return (np.empty(0, np.int64), np.empty(0, np.int64)), np.empty(0, np.int64)
    bodies = Bodies(x, v, m, rt)
    ei, ej = contact_pairs(bodies, "overlap", G)
    key = _pair_key(ids[ei], ids[ej])
    merging = _pair_key(*(ids[k] for k in contact_pairs(bodies, rule, G)))
    key = np.unique(key[~np.isin(key, merging)])
    return (key >> 31, key & (2 ** 31 - 1)), key


def update_exemptions(exempt, key, merges, merges_seen, n_ids, ids, x, v, m, rt, rule, G, horizon, rc):
    """The exemption list after the mergers logged in ``merges`` since entry ``merges_seen``
    (an absorbed body's exemptions handed on to its survivor; pairs parted or gone leave it),
    for bodies ids (< ``n_ids``) at x, v, m with true radii rt. The collision radii ``rc``
    (the true radii on entry) of bodies in exempt pairs that pass are cut in place to 0.999 of
    the pair's smallest separation on straight lines during the next ``horizon`` seconds
    (module docstring). Returns ((a, b), key)."""
    a, b = exempt
    if a.size:
        new = len(merges["t"]) - merges_seen
        if new:  # an exempt body absorbed into another hands its exemptions to the survivor
            alias = np.arange(n_ids, dtype=np.int64)
            alias[np.asarray(merges["absorbed"][-new:], np.int64)] = \
                np.asarray(merges["survivor"][-new:], np.int64)
            while True:
                nxt = alias[alias]
                if np.array_equal(nxt, alias):
                    break
                alias = nxt
            a, b = alias[a], alias[b]
            key, first = np.unique(_pair_key(a, b), return_index=True)
            a, b = a[first], b[first]
        index = np.full(n_ids, -1, np.int64)
        index[ids] = np.arange(ids.size)
        ia, ib = index[a], index[b]
        ok = (ia >= 0) & (ib >= 0) & (a != b)
        keep = np.zeros(a.size, np.bool_)
        keep[ok] = _exempt_pass(ia[ok], ib[ok], x, v, m, rt, G, RULE_CODES[rule], horizon, rc)
        a, b, key = a[keep], b[keep], key[keep]
    return (a, b), key


def is_exempt(keys, lineage, ui, uj) -> bool:
    """Whether bodies ui, uj (or bodies they absorbed since the last update, ``lineage``) form
    an exempt pair (``keys``: the list's sorted pair keys)."""
    for a in lineage.get(ui, (ui,)):
        for b in lineage.get(uj, (uj,)):
            k = min(a, b) << 31 | max(a, b)
            i = int(keys.searchsorted(k))
            if i < keys.size and int(keys[i]) == k:
                return True
    return False


def exempt_pair_passes(raw, i, j, rule, G) -> bool:
    """Whether the exempt pair of REBOUND rows i, j passes through itself now under ``rule``:
    unbound ("mutual"), unbound and separating ("bound") or separating ("approaching")
    (plain Python floats: this runs in the collision callback)."""
    it = raw.item
    dx, dy, dz = it(i, 0) - it(j, 0), it(i, 1) - it(j, 1), it(i, 2) - it(j, 2)
    ux, uy, uz = it(i, 3) - it(j, 3), it(i, 4) - it(j, 4), it(i, 5) - it(j, 5)
    unbound = rule == "approaching" or (
        (ux * ux + uy * uy + uz * uz) * math.sqrt(dx * dx + dy * dy + dz * dz)
        > 2.0 * G * (it(i, 9) + it(j, 9)))
    return unbound and (rule == "mutual" or dx * ux + dy * uy + dz * uz > 0.0)


def inherit(lineage, survivor, absorbed) -> None:
    """The survivor of a merger inherits the absorbed body's exemptions until the next update."""
    lineage[survivor] = lineage.get(survivor, [survivor]) + lineage.pop(absorbed, [absorbed])
