"""Bodies leaving the reaccumulation: escapers and ballistic bodies (Section 2.3).

The paper follows every fragment for 50,000 steps of 5 s; two things keep that affordable
and REBOUND's tree valid:

* Escapers: every ``check_interval`` steps, bodies beyond the cut-off radius (``cutoff_factor``
  times the parent-body radius R_pb, from the barycentre of the bodies in REBOUND) that are
  unbound (0.5 |v - v_c|^2 > G M(<r) / r, M(<r) the mass inside their distance), moving
  outwards and that can no longer merge with any other body (none is bound to them, none
  approaches them on a line passing within 1.2 times the gravitationally focused collision
  radius: :func:`_may_meet`) leave
  the simulation for the ``escaped`` table, with their state and time. Escaping fragments
  that still reaccumulate among themselves therefore stay.
* Ballistic bodies: REBOUND's linetree search widens every particle's walk by dt times the
  largest speed in the simulation, so one fast fragment makes the search O(N^2) (measured:
  0.09 -> 5.7 s/step at N = 1e4 with one 5 km/s body). Unbound outgoing bodies faster than
  ``ballistic_factor`` v_esc are therefore moved out of REBOUND and integrated outside it, in the
  monopole field G M(<r) of the REBOUND bodies (their own gravity on the cloud and on each
  other is neglected), with their collisions along straight-line segments against every
  REBOUND body and every other ballistic body tested in numba and merged by the same rule.
  They join the escaped table at the cut-off radius like the others.

The numba kernels below (the mass profile M(<r), the ballistic kick, the straight-segment
contact search and the may-still-merge test) and the free functions built on them take
plain arrays; the run (:class:`~sph.reaccumulation.nbody.Reaccumulation`) calls them at its
checks and in its ballistic step. ``ballistic`` is a dict of arrays id, x (n, 3), v (n, 3),
m, r; ``escaped`` a dict of lists id, t, m, r, x, v, distance; ``profile`` the tuple
(rs, menc, ms, c) of :func:`mass_profile`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange



@njit(cache=True)
def _enclosed_profile(x, m, c):
    """Distances from c sorted, and the mass inside each (exclusive of the body itself)."""
    n = m.shape[0]
    d = np.empty(n)
    for i in range(n):
        d[i] = math.sqrt((x[i, 0] - c[0]) ** 2 + (x[i, 1] - c[1]) ** 2 + (x[i, 2] - c[2]) ** 2)
    order = np.argsort(d)
    rs = d[order]
    menc = np.cumsum(m[order]) - m[order]
    return rs, menc, d, order


@njit(cache=True)
def _mass_inside(rs, menc, ms, r):
    """M(<r) from the sorted profile: mass of the bodies strictly closer than r."""
    k = np.searchsorted(rs, r)
    if k == 0:
        return 0.0
    return menc[k - 1] + ms[k - 1]


@njit(cache=True)
def _ballistic_kick(bx, bv, dt, c, rs, menc, ms, G):
    for b in range(bx.shape[0]):
        dx = bx[b, 0] - c[0]
        dy = bx[b, 1] - c[1]
        dz = bx[b, 2] - c[2]
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        if r <= 0.0:
            continue
        a = -G * _mass_inside(rs, menc, ms, r) / (r * r * r)
        bv[b, 0] += a * dx * dt
        bv[b, 1] += a * dy * dt
        bv[b, 2] += a * dz * dt


@njit(cache=True)
def _first_contact(d0x, d0y, d0z, wx, wy, wz, rsum, dt, skip_receding):
    """Earliest tau in [0, dt] with |d0 + w tau| <= rsum, or -1 (straight-line motion); with
    ``skip_receding`` a pair overlapping at the start and receding does not count."""
    c = d0x * d0x + d0y * d0y + d0z * d0z - rsum * rsum
    a = wx * wx + wy * wy + wz * wz
    bq = d0x * wx + d0y * wy + d0z * wz
    if c <= 0.0:
        return -1.0 if skip_receding and bq >= 0.0 else 0.0
    if a <= 0.0 or bq >= 0.0:
        return -1.0
    disc = bq * bq - a * c
    if disc < 0.0:
        return -1.0
    tau = (-bq - math.sqrt(disc)) / a
    return tau if tau <= dt else -1.0


def _ballistic_contacts_impl(bx0, bx1, br, raw, dt, skip_receding):
    """For each ballistic body, its earliest contact during the step along straight segments
    (bx0 -> bx1) with a REBOUND body (raw particle rows, end-of-step state, moved back by v dt)
    or with another ballistic body (receding overlaps skipped if ``skip_receding``). Returns
    (kind 0/1 rebound/2 ballistic, index, tau)."""
    nb = bx0.shape[0]
    n = raw.shape[0]
    kind = np.zeros(nb, np.int64)
    index = np.full(nb, -1, np.int64)
    when = np.full(nb, np.inf)
    for b in prange(nb):
        ux = (bx1[b, 0] - bx0[b, 0]) / dt
        uy = (bx1[b, 1] - bx0[b, 1]) / dt
        uz = (bx1[b, 2] - bx0[b, 2]) / dt
        mx = 0.5 * (bx0[b, 0] + bx1[b, 0])
        my = 0.5 * (bx0[b, 1] + bx1[b, 1])
        mz = 0.5 * (bx0[b, 2] + bx1[b, 2])
        half = 0.5 * math.sqrt(ux * ux + uy * uy + uz * uz) * dt
        for j in range(n):
            vx, vy, vz = raw[j, 3], raw[j, 4], raw[j, 5]
            # quick reject: the two segments' bounding spheres do not meet
            cx = raw[j, 0] - 0.5 * vx * dt - mx
            cy = raw[j, 1] - 0.5 * vy * dt - my
            cz = raw[j, 2] - 0.5 * vz * dt - mz
            reach = half + 0.5 * math.sqrt(vx * vx + vy * vy + vz * vz) * dt + br[b] + raw[j, 10]
            if cx * cx + cy * cy + cz * cz > reach * reach:
                continue
            tau = _first_contact(bx0[b, 0] - (raw[j, 0] - vx * dt), bx0[b, 1] - (raw[j, 1] - vy * dt),
                                 bx0[b, 2] - (raw[j, 2] - vz * dt), ux - vx, uy - vy, uz - vz, br[b] + raw[j, 10], dt,
                                 skip_receding)
            if tau >= 0.0 and tau < when[b]:
                when[b] = tau
                kind[b] = 1
                index[b] = j
        for k in range(nb):
            if k == b:
                continue
            tau = _first_contact(bx0[b, 0] - bx0[k, 0], bx0[b, 1] - bx0[k, 1], bx0[b, 2] - bx0[k, 2],
                                 ux - (bx1[k, 0] - bx0[k, 0]) / dt, uy - (bx1[k, 1] - bx0[k, 1]) / dt,
                                 uz - (bx1[k, 2] - bx0[k, 2]) / dt, br[b] + br[k], dt, skip_receding)
            if tau >= 0.0 and tau < when[b]:
                when[b] = tau
                kind[b] = 2
                index[b] = k
    return kind, index, when


@njit(cache=True)
def _may_meet(cand, x, v, m, r, G, margin):
    """For each candidate body, whether some other body could still merge with it: a pair
    bound to each other (|dv|^2 |dx| <= 2 G (m_i + m_j)), or approaching with a straight-line
    impact parameter b below the gravitationally focused collision radius,
    b^2 < margin (r_i + r_j)^2 (1 + 2 G (m_i + m_j) / ((r_i + r_j) |dv|^2))."""
    n = m.shape[0]
    out = np.zeros(cand.shape[0], np.bool_)
    for k in range(cand.shape[0]):
        i = cand[k]
        for j in range(n):
            if j == i:
                continue
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            ux = v[i, 0] - v[j, 0]
            uy = v[i, 1] - v[j, 1]
            uz = v[i, 2] - v[j, 2]
            d2 = dx * dx + dy * dy + dz * dz
            u2 = ux * ux + uy * uy + uz * uz
            if u2 * math.sqrt(d2) <= 2.0 * G * (m[i] + m[j]):
                out[k] = True
                break
            du = dx * ux + dy * uy + dz * uz
            if du < 0.0:
                rs = r[i] + r[j]
                b2_max = margin * rs * rs * (1.0 + 2.0 * G * (m[i] + m[j]) / (rs * u2))
                if d2 - du * du / u2 < b2_max:
                    out[k] = True
                    break
    return out


# Per-step kernels: a parallel region costs milliseconds of thread wake-up on a busy machine
# (measured 7 ms vs 10 us serial for 150 bodies at load 6 on 2 cores), so the parallel version
# is used only when there are many pairs to test.
_ballistic_contacts_serial = njit(cache=True)(_ballistic_contacts_impl)
_ballistic_contacts_parallel = njit(cache=True, parallel=True)(_ballistic_contacts_impl)
_PARALLEL_PAIRS = 2_000_000


def _ballistic_contacts(bx0, bx1, br, raw, dt, skip_receding=False):
    n_pairs = bx0.shape[0] * (raw.shape[0] + bx0.shape[0])
    fn = _ballistic_contacts_parallel if n_pairs > _PARALLEL_PAIRS else _ballistic_contacts_serial
    return fn(bx0, bx1, br, raw, dt, skip_receding)


# ---------------------------------------------------------------------------------------------
# the checks


def mass_profile(x, m):
    """Mass profile M(<r) about the barycentre of the bodies (x, m) in REBOUND, for the
    ballistic bodies: (distances sorted, mass inside each, their masses, the barycentre)."""
    c = (m[:, None] * x).sum(axis=0) / m.sum() if m.size else np.zeros(3)
    rs, menc, d, order = _enclosed_profile(x, m, c)
    return rs, menc, m[order], c


def may_still_merge(cand, x, v, m, r, ballistic, G):
    """Which candidate escapers (indices into the REBOUND bodies x, v, m, r followed by the
    ballistic ones) could still merge with another body (in REBOUND or ballistic): those stay
    until they cannot (:func:`_may_meet`)."""
    b = ballistic
    allx = np.concatenate([x, b["x"]])
    allv = np.concatenate([v, b["v"]])
    return _may_meet(np.asarray(cand, np.int64), allx, allv, np.concatenate([m, b["m"]]),
                     np.concatenate([r, b["r"]]), G, 1.5)


def rebound_escapers(x, v, m, r, ballistic, cutoff, v_ballistic, G):
    """Masks (escape, ballistic) of the REBOUND bodies x, v, m, r (at least one) and their
    distances from the barycentre: unbound, outgoing bodies beyond ``cutoff`` that can no
    longer merge escape; unbound, outgoing bodies faster than ``v_ballistic`` (relative to
    the barycentre) that do not escape turn ballistic."""
    M = m.sum()
    c = (m[:, None] * x).sum(axis=0) / M
    vc = (m[:, None] * v).sum(axis=0) / M
    rs, menc, d, order = _enclosed_profile(x, m, c)
    minside = np.empty(m.size)
    minside[order] = menc
    dv = v - vc
    speed2 = np.einsum("ij,ij->i", dv, dv)
    unbound = 0.5 * speed2 * np.maximum(d, 1e-300) > G * minside
    out = np.einsum("ij,ij->i", x - c, dv) > 0.0
    esc = unbound & out & (d > cutoff)
    if np.any(esc):
        esc[esc] = ~may_still_merge(np.flatnonzero(esc), x, v, m, r, ballistic, G)
    fast = unbound & out & ~esc & (speed2 > v_ballistic ** 2)
    return esc, fast, d


def ballistic_transfers(ballistic, profile, x, v, m, r, cutoff, box, G):
    """Masks (escape, back to REBOUND) of the ballistic bodies and their distances from the
    barycentre of the REBOUND bodies x, v, m, r (``profile``): those beyond ``cutoff`` that
    are unbound, outgoing and can no longer merge escape; any that turned bound or
    inward-moving return to REBOUND if they lie within ``box`` (per coordinate)."""
    b = ballistic
    rs, menc, ms, c = profile
    rel = b["x"] - c
    d = np.linalg.norm(rel, axis=1)
    out = np.einsum("ij,ij->i", rel, b["v"]) > 0.0
    minside = np.array([_mass_inside(rs, menc, ms, di) for di in d])
    unbound = 0.5 * np.einsum("ij,ij->i", b["v"], b["v"]) * d > G * minside
    esc = (d > cutoff) & out & unbound
    if np.any(esc):
        n = m.size
        esc[esc] = ~may_still_merge(n + np.flatnonzero(esc), x, v, m, r, ballistic, G)
    back = ~esc & ~(out & unbound) & (np.max(np.abs(b["x"]), axis=1) < box)
    return esc, back, d


def add_ballistic(ballistic, ids, x, v, m, r) -> None:
    """Append bodies to the ballistic arrays."""
    b = ballistic
    for k, arr in (("id", ids), ("x", x), ("v", v), ("m", m), ("r", r)):
        b[k] = np.concatenate([b[k], arr])


def record_escape(escaped, t, ids, x, v, m, r, distance) -> None:
    """Append bodies escaping at time t to the escaped table."""
    e = escaped
    e["distance"].extend(distance.tolist())
    e["id"].extend(ids.tolist())
    e["t"].extend([t] * ids.size)
    e["m"].extend(m.tolist())
    e["r"].extend(r.tolist())
    e["x"].extend(x.tolist())
    e["v"].extend(v.tolist())


def ballistic_drift(ballistic, profile, dt, G):
    """Kick-drift-kick of the ballistic bodies over dt in the monopole field of the REBOUND
    bodies (``profile``), in place; returns their positions at the start of the step."""
    b = ballistic
    rs, menc, ms, c = profile
    x0 = b["x"].copy()
    _ballistic_kick(b["x"], b["v"], 0.5 * dt, c, rs, menc, ms, G)
    b["x"] += b["v"] * dt
    _ballistic_kick(b["x"], b["v"], 0.5 * dt, c, rs, menc, ms, G)
    return x0
