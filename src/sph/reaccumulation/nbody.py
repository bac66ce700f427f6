"""Gravitational reaccumulation of the handed-off spheres on REBOUND (Section 2.3).

The only module of the project that imports rebound. Leapfrog, tree gravity (opening angle
0.5 by default), collision search along the straight-line trajectories of each step
(``linetree``) and perfect merging (mass, momentum and volume conserved; the merged body at
the centre of mass), in SI units (G = 6.674e-11). Defaults are the paper's: dt = 5 s and
50,000 steps (the run lasts ``dt * n_steps`` of simulated time).

Three things keep the run complete and REBOUND's tree valid:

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
  ``ballistic_factor`` v_esc are therefore moved out of REBOUND and integrated here, in the
  monopole field G M(<r) of the REBOUND bodies (their own gravity on the cloud and on each
  other is neglected), with their collisions along straight-line segments against every
  REBOUND body and every other ballistic body tested in numba and merged by the same rule.
  They join the escaped table at the cut-off radius like the others.
* The tree box (``root_size``, centred on the origin) is sized to the cut-off radius plus the
  largest drift between checks, and the simulation is rebuilt with a larger box before a
  bound body could leave it.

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

Contacts found during a step (pairs not exempt) follow ``collision_model``:

* ``"merge"`` (default; the paper's pkdgrav runs, "perfect sticking only, no bouncing"): every
  contact merges.
* ``"merge_or_bounce"`` (OpenSPH's reaccumulation preset, ``MergingCollisionHandler`` with an
  ``ElasticBounceHandler`` fallback): a pair merges when it is slow, |v_rel|^2 merge_limit <
  2 G (m_1 + m_2) / (R_1 + R_2) (OpenSPH: merge_limit 4, i.e. below half the mutual escape
  speed), and the merger would spin below breakup, |omega|^2 rotation_limit <= G M / R^3 with
  omega = L / (0.4 M R^2) and L the pair's spin plus orbital angular momentum about its centre
  of mass; otherwise it bounces, its relative velocity at the contact point split along the
  line of centres, the normal part reversed and scaled by restitution_normal (0.5) and the
  tangential part by restitution_tangent (1). A pair overlapping while it recedes (after a
  bounce) passes. Bodies then carry a spin angular momentum (zero at the hand-off: SPH
  particles have none), summed over their mergers; with restitution_tangent < 1 a bounce loses
  angular momentum, as in OpenSPH.

Checkpoints (our own HDF5, written atomically) hold the full state: REBOUND's particles in
their order, REBOUND's collision-shuffling seed, the ballistic bodies, the escaped table and
the merge log. A resumed run continues bit for bit as if it had not been interrupted (the
tree is rebuilt every step in REBOUND 5, verified by the tests).

Cheaper settings ("model only what the scene needs"; see docs/performance.md for their
measured effect): ``dt_max`` (the step grows as dt * t / dt_growth_time up to dt_max once the
cloud has expanded), ``quiet_time`` (stop when no merger happened for that long) and a
smaller ``cutoff_factor`` (drop unbound outgoing bodies sooner).
"""
from __future__ import annotations

import ctypes
import dataclasses
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rebound
from numba import njit, prange

from fits.units import in_range, positive
from sph.handoff.bodies import G_SI, Bodies
from sph.handoff.contacts import CONTACT_RULES, RULE_CODES, contact_pairs

# Layout of struct reb_particle in REBOUND 5.2 (14 doubles): x y z vx vy vz ax ay az m r name ap sim.
_PSIZE = ctypes.sizeof(rebound.Particle) // 8
_COL = {"x": rebound.Particle.x.offset // 8, "vx": rebound.Particle.vx.offset // 8,
        "m": rebound.Particle.m.offset // 8, "r": rebound.Particle.r.offset // 8,
        "ap": rebound.Particle.ap.offset // 8}
if ctypes.sizeof(rebound.Particle) % 8 or _COL != {"x": 0, "vx": 3, "m": 9, "r": 10, "ap": 12}:
    raise ImportError(f"sph.reaccumulation.nbody expects the REBOUND 5.2 particle layout, found {_COL} "
                      f"(rebound {rebound.__version__})")

CHECKPOINT_FORMAT = "asteroid-breakups reaccumulation checkpoint"
COLLISION_MODELS = ("merge", "merge_or_bounce")


@dataclass(frozen=True)
class ReaccumulationSettings:
    """Numerics of the reaccumulation (Section 2.3). Times in s, lengths in m.

    dt, n_steps
        Time step and number of steps of the paper (5 s, 50,000): the run covers dt * n_steps.
    opening_angle
        Tree opening angle [rad] (0.5, the paper's).
    G, softening
        Gravitational constant (SI) and Plummer softening length [m] (0: none; merging
        prevents close encounters).
    cutoff_factor, cutoff_radius
        Cut-off radius for escapers, in units of R_pb (the radius of the summed volume of all
        bodies), or in metres if ``cutoff_radius`` is given.
    contact_rule
        Which pairs found by the collision search merge (:func:`sph.handoff.contacts.contact_pairs`):
        ``"bound"`` lets a pair that overlapped already at the start of the step and separates
        faster than its mutual escape speed fly apart; ``"mutual"`` lets such a pair pass
        whenever it moves faster than its mutual escape speed, approaching or not;
        ``"approaching"`` lets it pass while it separates, bound or not (pkdgrav's);
        ``"overlap"`` merges every pair found (REBOUND's built-in behaviour). A pair that was
        apart at the start of the step always merges. Use the rule of the hand-off.
    collision_model
        What a contact found during a step does (module docstring): ``"merge"`` (the paper's
        perfect sticking) or ``"merge_or_bounce"`` (OpenSPH's).
    merge_limit, rotation_limit, restitution_normal, restitution_tangent
        Parameters of ``"merge_or_bounce"``: merge when |v_rel|^2 merge_limit is below the
        squared mutual escape speed 2 G (m_1 + m_2) / (R_1 + R_2) and |omega|^2 rotation_limit
        below G M / R^3; otherwise bounce with these coefficients of restitution (OpenSPH's
        preset: 4, 1, 0.5, 1).
    ballistic_factor
        Unbound outgoing bodies faster than this many v_esc are integrated ballistically
        outside REBOUND (module docstring); ``math.inf`` keeps every body in REBOUND.
    check_interval
        Steps between escaper / ballistic / box checks.
    dt_max, dt_growth_time
        Shortcut: dt(t) = min(dt_max, dt * max(1, t / dt_growth_time)). Off when dt_max is None.
    quiet_time
        Shortcut: stop when no merger happened during the last quiet_time [s]. Off when None.
    seed
        Seed of REBOUND's random order of resolving the collisions found in one step.
    checkpoint_interval
        Wall-clock seconds between checkpoints (when a checkpoint file is given).
    """

    dt: float = 5.0
    n_steps: int = 50_000
    opening_angle: float = 0.5
    G: float = G_SI
    softening: float = 0.0
    cutoff_factor: float = 20.0
    cutoff_radius: float | None = None
    contact_rule: str = "mutual"
    collision_model: str = "merge"
    merge_limit: float = 4.0
    rotation_limit: float = 1.0
    restitution_normal: float = 0.5
    restitution_tangent: float = 1.0
    ballistic_factor: float = 30.0
    check_interval: int = 10
    dt_max: float | None = None
    dt_growth_time: float | None = None
    quiet_time: float | None = None
    seed: int = 1
    checkpoint_interval: float = 300.0

    def __post_init__(self):
        positive(self.dt, "s", "dt")
        if int(self.n_steps) != self.n_steps or self.n_steps < 1:
            raise ValueError(f"n_steps must be an integer >= 1, got {self.n_steps!r}")
        in_range(self.opening_angle, "rad", "opening_angle", 0.0, 2.0)
        positive(self.G, "m3/(kg s2)", "G")
        in_range(self.softening, "m", "softening", 0.0, np.inf)
        positive(self.cutoff_factor, "", "cutoff_factor")
        if self.cutoff_radius is not None:
            positive(self.cutoff_radius, "m", "cutoff_radius")
        if self.contact_rule not in CONTACT_RULES:
            raise ValueError(f"contact_rule must be one of {CONTACT_RULES}, got {self.contact_rule!r}")
        if self.collision_model not in COLLISION_MODELS:
            raise ValueError(f"collision_model must be one of {COLLISION_MODELS}, got {self.collision_model!r}")
        positive(self.merge_limit, "", "merge_limit")
        in_range(self.rotation_limit, "", "rotation_limit", 0.0, np.inf)
        in_range(self.restitution_normal, "", "restitution_normal", 0.0, 1.0)
        in_range(self.restitution_tangent, "", "restitution_tangent", 0.0, 1.0)
        if not self.ballistic_factor > 1.0:
            raise ValueError(f"ballistic_factor must be > 1 (in units of v_esc) or inf, got {self.ballistic_factor!r}")
        if int(self.check_interval) != self.check_interval or self.check_interval < 1:
            raise ValueError(f"check_interval must be an integer >= 1, got {self.check_interval!r}")
        if self.dt_max is not None:
            positive(self.dt_max, "s", "dt_max")
            if self.dt_max < self.dt:
                raise ValueError(f"dt_max must be >= dt = {self.dt:g} s, got {self.dt_max:g}")
            positive(self.dt_growth_time if self.dt_growth_time is not None else 1.0, "s", "dt_growth_time")
        if self.quiet_time is not None:
            positive(self.quiet_time, "s", "quiet_time")
        if int(self.seed) != self.seed or not 0 <= self.seed < 2 ** 32:
            raise ValueError(f"seed must be an integer in [0, 2^32), got {self.seed!r}")
        positive(self.checkpoint_interval, "s", "checkpoint_interval")

    @property
    def duration(self) -> float:
        """Simulated time covered by the run [s]: dt * n_steps."""
        return self.dt * self.n_steps

    def step_at(self, t: float) -> float:
        """The time step at time t [s] (the dt_max shortcut, when on)."""
        if self.dt_max is None:
            return self.dt
        t_grow = self.dt_growth_time if self.dt_growth_time is not None else 200.0 * self.dt
        return min(self.dt_max, self.dt * max(1.0, t / t_grow))

    def to_dict(self) -> dict:
        return {k: v for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict) -> "ReaccumulationSettings":
        allowed = {f.name for f in dataclasses.fields(cls)}
        bad = sorted(set(d) - allowed)
        if bad:
            raise ValueError(f"unknown reaccumulation setting(s) {', '.join(bad)} (allowed: {', '.join(sorted(allowed))})")
        return cls(**d)

    def physics_key(self) -> dict:
        """The settings that change the result (all but the checkpoint cadence)."""
        d = self.to_dict()
        d.pop("checkpoint_interval")
        return d


@dataclass
class ReaccumulationResult:
    """Outcome of the reaccumulation. Bodies are identified by the integer ids they were given
    (their index in the handed-off :class:`~sph.handoff.spheres.Bodies` by default).

    ``bodies``/``ids``: the bodies left at ``t_end`` (in REBOUND or ballistic); ``escaped``: a
    dict of arrays id, t, m, r, x (n, 3), v (n, 3) and distance (from the barycentre of the
    REBOUND bodies) of the bodies removed at the cut-off radius; ``merges``: arrays t, survivor, absorbed (ids) in the order they happened;
    ``history``: arrays step, t, dt, n_rebound, n_ballistic, n_escaped, n_merges, wall;
    ``n_bounces``: bounces of the ``"merge_or_bounce"`` collision model.
    """

    bodies: Bodies
    ids: np.ndarray
    escaped: dict
    merges: dict
    t_end: float
    steps: int
    stop_reason: str
    wall_time: float
    history: dict
    settings: ReaccumulationSettings
    cutoff_radius: float
    R_pb: float
    v_esc: float
    n_bounces: int = 0

    @property
    def n_fragments(self) -> int:
        return len(self.bodies) + self.escaped["id"].size

    def fragments(self) -> tuple[np.ndarray, Bodies, np.ndarray]:
        """(ids, bodies, escaped flag) of every fragment: the bodies left at t_end and the
        escaped ones, the latter drifted on straight lines from their escape time to t_end
        (gravity beyond the cut-off radius neglected)."""
        e = self.escaped
        dt = (self.t_end - e["t"])[:, None]
        x = np.concatenate([self.bodies.x, e["x"] + e["v"] * dt])
        v = np.concatenate([self.bodies.v, e["v"]])
        m = np.concatenate([self.bodies.m, e["m"]])
        r = np.concatenate([self.bodies.r, e["r"]])
        ids = np.concatenate([self.ids, e["id"]]).astype(np.int64)
        flag = np.concatenate([np.zeros(len(self.bodies), bool), np.ones(e["id"].size, bool)])
        return ids, Bodies(x, v, m, r), flag

    # -- HDF5 ----------------------------------------------------------------------------------
    def write(self, group) -> None:
        """Store into an open h5py group."""
        g = group
        for name, arr in (("x", self.bodies.x), ("v", self.bodies.v), ("m", self.bodies.m), ("r", self.bodies.r),
                          ("id", self.ids)):
            g.create_dataset(f"bodies/{name}", data=arr)
        for name, arr in self.escaped.items():
            g.create_dataset(f"escaped/{name}", data=arr)
        for name, arr in self.merges.items():
            g.create_dataset(f"merges/{name}", data=arr)
        for name, arr in self.history.items():
            g.create_dataset(f"history/{name}", data=arr)
        g.attrs.update({"t_end": self.t_end, "steps": self.steps, "stop_reason": self.stop_reason,
                        "wall_time": self.wall_time, "settings": json.dumps(self.settings.to_dict()),
                        "cutoff_radius": self.cutoff_radius, "R_pb": self.R_pb, "v_esc": self.v_esc,
                        "n_bounces": self.n_bounces})

    @classmethod
    def read(cls, group) -> "ReaccumulationResult":
        g = group
        b = Bodies(g["bodies/x"][()], g["bodies/v"][()], g["bodies/m"][()], g["bodies/r"][()])
        a = g.attrs
        return cls(b, g["bodies/id"][()], {k: g["escaped"][k][()] for k in g["escaped"]},
                   {k: g["merges"][k][()] for k in g["merges"]}, float(a["t_end"]), int(a["steps"]),
                   str(a["stop_reason"]), float(a["wall_time"]), {k: g["history"][k][()] for k in g["history"]},
                   ReaccumulationSettings.from_dict(json.loads(a["settings"])), float(a["cutoff_radius"]),
                   float(a["R_pb"]), float(a["v_esc"]), int(a.get("n_bounces", 0)))


# ---------------------------------------------------------------------------------------------
# numba kernels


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
# REBOUND adapter


def _raw_view(sim) -> np.ndarray:
    """The particle array of ``sim`` as a writable float64 (N, 14) view (no copy)."""
    n = sim.N
    if n == 0:
        return np.empty((0, _PSIZE))
    addr = ctypes.addressof(sim._particles.contents)
    buf = (ctypes.c_double * (n * _PSIZE)).from_address(addr)
    return np.frombuffer(buf, dtype=np.float64).reshape(n, _PSIZE)


def _merge_into(raw, s, m2, x2, v2, r2):
    """Perfect merge of a body (m2, x2, v2, r2) into row s of ``raw``: the merged body has the
    summed mass and volume, the centre-of-mass position and the total momentum."""
    m1 = raw[s, 9]
    M = m1 + m2
    raw[s, 0:3] = (m1 * raw[s, 0:3] + m2 * x2) / M
    raw[s, 3:6] = (m1 * raw[s, 3:6] + m2 * v2) / M
    raw[s, 9] = M
    raw[s, 10] = np.cbrt(raw[s, 10] ** 3 + r2 ** 3)


def _encounter(m1, x1, v1, r1, L1, m2, x2, v2, r2, L2, dt, s):
    """The ``"merge_or_bounce"`` outcome of a contact found during a step of ``dt`` (module
    docstring), from end-of-step states (3-tuples; r true radii, L spin angular momenta).

    The contact point is found by moving the pair back on straight lines to where the spheres
    touch (at most dt). Returns ("pass", None) for a pair that does not approach there,
    ("merge", L) with the merger's spin angular momentum about its centre of mass, or
    ("bounce", (dv1, dv2)), the two velocity changes (momentum conserved)."""
    d = [x1[k] - x2[k] for k in range(3)]
    u = [v1[k] - v2[k] for k in range(3)]
    rs = r1 + r2
    d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    du = d[0] * u[0] + d[1] * u[1] + d[2] * u[2]
    u2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
    if u2 == 0.0 or (d2 < rs * rs and du >= 0.0):
        return "pass", None  # at rest, or an overlapping pair that recedes
    tau = (du + math.sqrt(max(du * du - u2 * (d2 - rs * rs), 0.0))) / u2
    tau = min(max(tau, 0.0), dt)
    c = [d[k] - u[k] * tau for k in range(3)]
    cn = math.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
    n = [c[k] / cn for k in range(3)] if cn > 0.0 else [d[k] / math.sqrt(d2) for k in range(3)]
    un = u[0] * n[0] + u[1] * n[1] + u[2] * n[2]
    if un >= 0.0:
        return "pass", None
    M = m1 + m2
    mu = m1 * m2 / M
    L = [L1[0] + L2[0] + mu * (d[1] * u[2] - d[2] * u[1]),
         L1[1] + L2[1] + mu * (d[2] * u[0] - d[0] * u[2]),
         L1[2] + L2[2] + mu * (d[0] * u[1] - d[1] * u[0])]
    R = (r1 ** 3 + r2 ** 3) ** (1.0 / 3.0)
    omega2 = (L[0] * L[0] + L[1] * L[1] + L[2] * L[2]) / (0.4 * M * R * R) ** 2
    if u2 * s.merge_limit < 2.0 * s.G * M / rs and omega2 * s.rotation_limit <= s.G * M / R ** 3:
        return "merge", L
    # u' = e_t u_t - e_n u_n in the pair's centre-of-mass frame
    du_ = [(s.restitution_tangent - 1.0) * (u[k] - un * n[k]) - (s.restitution_normal + 1.0) * un * n[k]
           for k in range(3)]
    return "bounce", ([m2 / M * du_[k] for k in range(3)], [-m1 / M * du_[k] for k in range(3)])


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


def _uid(raw, k) -> int:
    return int(raw[k, 12:13].view(np.uint64)[0])


class Reaccumulation:
    """One reaccumulation run: ``Reaccumulation(bodies, settings).run()``.

    ``ids`` label the bodies (default 0..N-1); ``checkpoint`` is an HDF5 path written every
    ``settings.checkpoint_interval`` wall seconds and at the end; ``progress`` shows a stderr
    progress line. :meth:`resume` restarts from a checkpoint.
    """

    def __init__(self, bodies: Bodies, settings: ReaccumulationSettings = ReaccumulationSettings(), *,
                 ids=None, checkpoint=None, progress: bool = False):
        if len(bodies) == 0:
            raise ValueError("reaccumulation needs at least one body")
        ids = np.arange(len(bodies), dtype=np.int64) if ids is None else np.asarray(ids, np.int64)
        if ids.shape != (len(bodies),) or np.unique(ids).size != ids.size or np.any(ids < 0) or np.any(ids >= 2 ** 31):
            raise ValueError("ids must be distinct integers in [0, 2^31), one per body")
        self._setup(settings, float(np.cbrt(np.sum(bodies.r ** 3))), bodies.total_mass, checkpoint, progress)
        self.true_r = np.full(int(ids.max()) + 1, np.nan)
        self.true_r[ids] = bodies.r
        if self._bounce:
            self.spin = np.zeros((self.true_r.size, 3))
        self._pending = (bodies, ids, None)

    def _setup(self, settings, R_pb, total_mass, checkpoint, progress):
        self.settings = settings
        self.checkpoint = None if checkpoint is None else Path(checkpoint)
        self.progress = progress
        self.R_pb = R_pb
        self.v_esc = math.sqrt(2.0 * settings.G * total_mass / R_pb)
        self.cutoff = settings.cutoff_radius if settings.cutoff_radius is not None else settings.cutoff_factor * R_pb
        self.v_ballistic = settings.ballistic_factor * self.v_esc
        self.t = 0.0
        self.step = 0
        self.dt = settings.step_at(0.0)
        self.rand_seed = settings.seed
        self.last_merge_t = 0.0
        self.checked_step = -1
        self.wall_before = 0.0
        self.root_size = 0.0
        self.ballistic = {"id": np.empty(0, np.int64), "x": np.empty((0, 3)), "v": np.empty((0, 3)),
                          "m": np.empty(0), "r": np.empty(0)}
        self.escaped = {"id": [], "t": [], "m": [], "r": [], "x": [], "v": [], "distance": []}
        self.merges = {"t": [], "survivor": [], "absorbed": []}
        self.history = {k: [] for k in ("step", "t", "dt", "n_rebound", "n_ballistic", "n_escaped", "n_merges", "wall")}
        self.sim = None
        self.true_r = np.empty(0)
        self._exempt = (np.empty(0, np.int64), np.empty(0, np.int64))  # id pairs (module docstring)
        self._exempt_key = np.empty(0, np.int64)  # their _pair_key, sorted
        self._lineage = {}  # survivor id -> ids it absorbed since the last _shrink (with itself)
        self._merges_seen = 0
        self._rule = settings.contact_rule
        self._bounce = settings.collision_model == "merge_or_bounce"
        self.spin = None  # spin angular momentum per body id ("merge_or_bounce" only)
        self.n_bounces = 0
        self._wall0 = time.perf_counter()

    # -- set-up --------------------------------------------------------------------------------
    def _build(self, ids, x, v, m, r, root_size=None):
        """A new REBOUND simulation holding these bodies, in this order."""
        s = self.settings
        sim = rebound.Simulation()
        sim.G = s.G
        sim.integrator = "leapfrog"
        sim.gravity = "tree"
        sim.collision = "linetree"
        sim.opening_angle2 = s.opening_angle ** 2
        sim.softening = s.softening
        # room for the cut-off sphere plus the largest drift between two checks (box checks
        # in _check rebuild with a larger box before anything could leave it)
        v_max = float(np.max(np.abs(v))) if v.size else 0.0
        v_margin = min(self.v_ballistic, 2.0 * v_max + self.v_esc)
        need = 2.0 * (max(self.cutoff, float(np.max(np.abs(x))) if x.size else 0.0)
                      + v_margin * s.check_interval * max(self.dt, s.step_at(s.duration)))
        self.root_size = float(max(root_size or 0.0, 1.05 * need))
        sim.root_size = self.root_size
        sim.t = self.t
        sim.dt = self.dt
        for i in range(m.size):
            sim.add(m=m[i], r=r[i], x=x[i, 0], y=x[i, 1], z=x[i, 2], vx=v[i, 0], vy=v[i, 1], vz=v[i, 2])
        sim.rand_seed = int(self.rand_seed)
        self._resolve_cb = self._resolve  # REBOUND keeps only a C pointer: hold the Python object
        sim.collision_resolve = self._resolve_cb
        self.sim = sim
        self._refresh()
        if m.size:
            self._raw[:, _COL["ap"]] = np.asarray(ids, np.int64).astype(np.uint64).view(np.float64)

    def _add(self, ids, x, v, m, r):
        for i in range(m.size):
            self.sim.add(m=m[i], r=r[i], x=x[i, 0], y=x[i, 1], z=x[i, 2], vx=v[i, 0], vy=v[i, 1], vz=v[i, 2])
        self._refresh()
        self._raw[-m.size:, _COL["ap"]] = np.asarray(ids, np.int64).astype(np.uint64).view(np.float64)

    def _refresh(self):
        self._raw = _raw_view(self.sim)
        self._raw_u = self._raw.view(np.uint64)

    def _arrays(self):
        """ids, x, v, m and *true* radii of the bodies in REBOUND (copies)."""
        raw = self._raw
        ids = raw[:, _COL["ap"]].copy().view(np.uint64).astype(np.int64)
        return ids, raw[:, 0:3].copy(), raw[:, 3:6].copy(), raw[:, 9].copy(), self.true_r[ids]

    def _exempt_from_contacts(self):
        """A new run's exemption list: the pairs overlapping now that the contact rule lets
        pass (:func:`sph.handoff.contacts.contact_pairs` with "overlap" minus those with the rule)."""
        ids, x, v, m, rt = self._arrays()
        if self._rule == "overlap" or m.size < 2:
            return
        bodies = Bodies(x, v, m, rt)
        ei, ej = contact_pairs(bodies, "overlap", self.settings.G)
        key = _pair_key(ids[ei], ids[ej])
        merging = _pair_key(*(ids[k] for k in contact_pairs(bodies, self._rule, self.settings.G)))
        key = np.unique(key[~np.isin(key, merging)])
        self._exempt, self._exempt_key = (key >> 31, key & (2 ** 31 - 1)), key

    def _shrink(self):
        """Update the exemption list (mergers handed on to the survivor; pairs parted or gone
        leave it) and set the collision radii for the coming step: the true radius, except for
        bodies in exempt pairs that pass, cut to 0.999 of the pair's smallest separation on
        straight lines during the step (module docstring)."""
        ids, x, v, m, rt = self._arrays()
        rc = rt.copy()
        a, b = self._exempt
        key = self._exempt_key
        if a.size:
            new = len(self.merges["t"]) - self._merges_seen
            if new:  # an exempt body absorbed into another hands its exemptions to the survivor
                alias = np.arange(self.true_r.size, dtype=np.int64)
                alias[np.asarray(self.merges["absorbed"][-new:], np.int64)] = \
                    np.asarray(self.merges["survivor"][-new:], np.int64)
                while True:
                    nxt = alias[alias]
                    if np.array_equal(nxt, alias):
                        break
                    alias = nxt
                a, b = alias[a], alias[b]
                key, first = np.unique(_pair_key(a, b), return_index=True)
                a, b = a[first], b[first]
            index = np.full(self.true_r.size, -1, np.int64)
            index[ids] = np.arange(ids.size)
            ia, ib = index[a], index[b]
            ok = (ia >= 0) & (ib >= 0) & (a != b)
            keep = np.zeros(a.size, np.bool_)
            keep[ok] = _exempt_pass(ia[ok], ib[ok], x, v, m, rt, self.settings.G, RULE_CODES[self._rule],
                                    self.settings.step_at(self.t), rc)
            a, b, key = a[keep], b[keep], key[keep]
        self._exempt, self._exempt_key = (a, b), key
        self._merges_seen = len(self.merges["t"])
        self._lineage = {}
        self._raw[:, 10] = rc

    def _is_exempt(self, ui, uj) -> bool:
        """Whether bodies ui, uj (or bodies they absorbed since the last update) form an
        exempt pair."""
        keys = self._exempt_key
        for a in self._lineage.get(ui, (ui,)):
            for b in self._lineage.get(uj, (uj,)):
                k = min(a, b) << 31 | max(a, b)
                i = int(keys.searchsorted(k))
                if i < keys.size and int(keys[i]) == k:
                    return True
        return False

    def _resolve(self, sim_pointer, c):
        """REBOUND collision callback: perfect merging into the more massive body (plain Python
        floats: this runs once per pair found, up to ~1e5 times a step)."""
        raw = self._raw
        i, j = c.p1, c.p2
        ui, uj = self._raw_u.item(i, 12), self._raw_u.item(j, 12)
        tr = self.true_r
        if self._exempt_key.size and self._is_exempt(ui, uj):
            it = raw.item
            dx, dy, dz = it(i, 0) - it(j, 0), it(i, 1) - it(j, 1), it(i, 2) - it(j, 2)
            ux, uy, uz = it(i, 3) - it(j, 3), it(i, 4) - it(j, 4), it(i, 5) - it(j, 5)
            unbound = self._rule == "approaching" or (
                (ux * ux + uy * uy + uz * uz) * math.sqrt(dx * dx + dy * dy + dz * dz)
                > 2.0 * self.settings.G * (it(i, 9) + it(j, 9)))
            if unbound and (self._rule == "mutual" or dx * ux + dy * uy + dz * uz > 0.0):
                return 0  # an exempt pair passing through itself
            spin = self._merged_spin(i, j, ui, uj) if self._bounce else None
        elif self._bounce:
            it = raw.item
            outcome, value = _encounter(
                it(i, 9), (it(i, 0), it(i, 1), it(i, 2)), (it(i, 3), it(i, 4), it(i, 5)), tr[ui], self.spin[ui],
                it(j, 9), (it(j, 0), it(j, 1), it(j, 2)), (it(j, 3), it(j, 4), it(j, 5)), tr[uj], self.spin[uj],
                sim_pointer.contents.dt, self.settings)
            if outcome == "pass":
                return 0
            if outcome == "bounce":
                raw[i, 3:6] += value[0]
                raw[j, 3:6] += value[1]
                self.n_bounces += 1
                return 0
            spin = value
        if raw[i, 9] > raw[j, 9] or (raw[i, 9] == raw[j, 9] and i < j):
            s, a, us, ua = i, j, ui, uj
        else:
            s, a, us, ua = j, i, uj, ui
        if self._bounce:
            self.spin[us] = spin
        self._log_merge(sim_pointer.contents.t, us, ua)
        if self._exempt_key.size:  # the survivor inherits the absorbed body's exemptions at once
            self._lineage[us] = self._lineage.get(us, [us]) + self._lineage.pop(ua, [ua])
        tr[us] = np.cbrt(tr[us] ** 3 + tr[ua] ** 3)
        _merge_into(raw, s, raw[a, 9], raw[a, 0:3].copy(), raw[a, 3:6].copy(), raw[a, 10])
        raw[s, 10] = tr[us]  # a merged body collides with its true radius
        return 2 if a == j else 1

    def _merged_spin(self, i, j, ui, uj):
        """Spin angular momentum of the merger of REBOUND rows i, j (ids ui, uj): their spins
        plus their orbital angular momentum about the pair's centre of mass."""
        raw = self._raw
        mi, mj = raw[i, 9], raw[j, 9]
        return (self.spin[ui] + self.spin[uj]
                + mi * mj / (mi + mj) * np.cross(raw[i, 0:3] - raw[j, 0:3], raw[i, 3:6] - raw[j, 3:6]))

    def _log_merge(self, t, survivor, absorbed):
        self.merges["t"].append(t)
        self.merges["survivor"].append(survivor)
        self.merges["absorbed"].append(absorbed)
        self.last_merge_t = t

    def _set_profile(self, x, m):
        """Mass profile M(<r) about the barycentre of the REBOUND bodies (for ballistic bodies)."""
        c = (m[:, None] * x).sum(axis=0) / m.sum() if m.size else np.zeros(3)
        rs, menc, d, order = _enclosed_profile(x, m, c)
        self._profile = (rs, menc, m[order], c)

    # -- checks --------------------------------------------------------------------------------
    def _check(self):
        """Escapers, ballistic transfers and the tree box, every check_interval steps."""
        s = self.settings
        ids, x, v, m, r = self._arrays()
        bad = ~(np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(v), axis=1))
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise FloatingPointError(f"reaccumulation diverged at t = {self.t:g} s (step {self.step}): body id "
                                     f"{ids[k]} has x = {x[k]}, v = {v[k]}")
        remove = np.zeros(m.size, bool)
        if m.size:
            M = m.sum()
            c = (m[:, None] * x).sum(axis=0) / M
            vc = (m[:, None] * v).sum(axis=0) / M
            rs, menc, d, order = _enclosed_profile(x, m, c)
            minside = np.empty(m.size)
            minside[order] = menc
            dv = v - vc
            speed2 = np.einsum("ij,ij->i", dv, dv)
            unbound = 0.5 * speed2 * np.maximum(d, 1e-300) > s.G * minside
            out = np.einsum("ij,ij->i", x - c, dv) > 0.0
            esc = unbound & out & (d > self.cutoff)
            if np.any(esc):
                esc[esc] = ~self._may_still_merge(np.flatnonzero(esc), x, v, m, r)
            fast = unbound & out & ~esc & (speed2 > self.v_ballistic ** 2)
            if np.any(esc):
                self._escape(ids[esc], x[esc], v[esc], m[esc], r[esc], d[esc])
            if np.any(fast):
                b = self.ballistic
                for k, arr in (("id", ids[fast]), ("x", x[fast]), ("v", v[fast]), ("m", m[fast]), ("r", r[fast])):
                    b[k] = np.concatenate([b[k], arr])
            remove = esc | fast
        keep = ~remove
        rc = self._raw[:, 10].copy()
        horizon = s.check_interval * max(self.dt, s.step_at(self.t + s.check_interval * self.dt))
        far = float(np.max(np.abs(x[keep]) + np.abs(v[keep]) * horizon)) if np.any(keep) else 0.0
        grow = far > 0.49 * self.root_size
        if grow or int(remove.sum()) > 16:
            self.rand_seed = self.sim.rand_seed
            self._build(ids[keep], x[keep], v[keep], m[keep], rc[keep],
                        root_size=2.0 * self.root_size if grow else self.root_size)
        elif np.any(remove):
            for k in np.flatnonzero(remove)[::-1]:
                self.sim.remove(int(k))
            self._refresh()
        self._set_profile(x[keep], m[keep])
        if self.ballistic["id"].size:
            self._check_ballistic()
        self._shrink()
        self.checked_step = self.step

    def _may_still_merge(self, cand, x, v, m, r):
        """Which candidate escapers (indices into x...) could still merge with another body
        (in REBOUND or ballistic): those stay until they cannot (:func:`_may_meet`)."""
        b = self.ballistic
        allx = np.concatenate([x, b["x"]])
        allv = np.concatenate([v, b["v"]])
        return _may_meet(np.asarray(cand, np.int64), allx, allv, np.concatenate([m, b["m"]]),
                         np.concatenate([r, b["r"]]), self.settings.G, 1.5)

    def _check_ballistic(self):
        """Ballistic bodies beyond the cut-off escape; any that turned bound or inward-moving
        return to REBOUND."""
        b = self.ballistic
        rs, menc, ms, c = self._profile
        rel = b["x"] - c
        d = np.linalg.norm(rel, axis=1)
        out = np.einsum("ij,ij->i", rel, b["v"]) > 0.0
        minside = np.array([_mass_inside(rs, menc, ms, di) for di in d])
        unbound = 0.5 * np.einsum("ij,ij->i", b["v"], b["v"]) * d > self.settings.G * minside
        esc = (d > self.cutoff) & out & unbound
        if np.any(esc):
            ids, x, v, m, r = self._arrays()
            n = m.size
            esc[esc] = ~self._may_still_merge(n + np.flatnonzero(esc), x, v, m, r)
        back = ~esc & ~(out & unbound) & (np.max(np.abs(b["x"]), axis=1) < 0.45 * self.root_size)
        if np.any(esc):
            self._escape(b["id"][esc], b["x"][esc], b["v"][esc], b["m"][esc], b["r"][esc], d[esc])
        if np.any(back):
            self._add(b["id"][back], b["x"][back], b["v"][back], b["m"][back], b["r"][back])
        if np.any(esc | back):
            for k in b:
                b[k] = b[k][~(esc | back)]

    def _escape(self, ids, x, v, m, r, distance):
        e = self.escaped
        e["distance"].extend(distance.tolist())
        e["id"].extend(ids.tolist())
        e["t"].extend([self.t] * ids.size)
        e["m"].extend(m.tolist())
        e["r"].extend(r.tolist())
        e["x"].extend(x.tolist())
        e["v"].extend(v.tolist())

    # -- ballistic bodies ----------------------------------------------------------------------
    def _ballistic_step(self, dt):
        """Kick-drift-kick of the ballistic bodies in the monopole field of the REBOUND bodies,
        then their contacts along the step's straight segments, merged earliest first."""
        b = self.ballistic
        rs, menc, ms, c = self._profile
        x0 = b["x"].copy()
        _ballistic_kick(b["x"], b["v"], 0.5 * dt, c, rs, menc, ms, self.settings.G)
        b["x"] += b["v"] * dt
        _ballistic_kick(b["x"], b["v"], 0.5 * dt, c, rs, menc, ms, self.settings.G)
        kind, index, when = _ballistic_contacts(x0, b["x"], b["r"], self._raw, dt, self._bounce)
        hit = np.flatnonzero(kind > 0)
        if hit.size == 0:
            return
        gone = np.zeros(b["id"].size, bool)
        for k in hit[np.argsort(when[hit], kind="stable")]:
            if gone[k]:
                continue
            q = int(index[k])
            if self._bounce and not (kind[k] == 2 and gone[q]):
                if not self._ballistic_encounter(k, q, kind[k] == 1, dt):
                    continue
            if kind[k] == 1:
                uq = _uid(self._raw, q)
                self._log_merge(self.t, uq, int(b["id"][k]))
                self.true_r[uq] = np.cbrt(self.true_r[uq] ** 3 + b["r"][k] ** 3)
                _merge_into(self._raw, q, b["m"][k], b["x"][k], b["v"][k], b["r"][k])
                gone[k] = True
                continue
            if gone[q]:
                continue
            s_, a = (k, q) if (b["m"][k] > b["m"][q] or (b["m"][k] == b["m"][q] and k < q)) else (q, k)
            self._log_merge(self.t, int(b["id"][s_]), int(b["id"][a]))
            M = b["m"][s_] + b["m"][a]
            b["x"][s_] = (b["m"][s_] * b["x"][s_] + b["m"][a] * b["x"][a]) / M
            b["v"][s_] = (b["m"][s_] * b["v"][s_] + b["m"][a] * b["v"][a]) / M
            b["r"][s_] = np.cbrt(b["r"][s_] ** 3 + b["r"][a] ** 3)
            self.true_r[int(b["id"][s_])] = b["r"][s_]
            b["m"][s_] = M
            gone[a] = True
        for key in b:
            b[key] = b[key][~gone]

    def _ballistic_encounter(self, k, q, with_rebound, dt):
        """``"merge_or_bounce"`` for ballistic body k and REBOUND row q (``with_rebound``) or
        ballistic body q: apply a bounce and return False, or set the merger's spin (on the
        survivor's id) and return True."""
        b, raw = self.ballistic, self._raw
        uk = int(b["id"][k])
        if with_rebound:
            uq, mq, xq, vq = _uid(raw, q), raw[q, 9], raw[q, 0:3], raw[q, 3:6]
        else:
            uq, mq, xq, vq = int(b["id"][q]), b["m"][q], b["x"][q], b["v"][q]
        outcome, value = _encounter(b["m"][k], tuple(b["x"][k]), tuple(b["v"][k]), self.true_r[uk], self.spin[uk],
                                    mq, tuple(xq), tuple(vq), self.true_r[uq], self.spin[uq], dt, self.settings)
        if outcome == "pass":
            return False
        if outcome == "bounce":
            b["v"][k] += value[0]
            vq += value[1]  # a view into raw or the ballistic arrays
            self.n_bounces += 1
            return False
        survivor = uq if with_rebound or b["m"][q] > b["m"][k] or (b["m"][q] == b["m"][k] and q < k) else uk
        self.spin[survivor] = value
        return True

    # -- checkpoints ---------------------------------------------------------------------------
    def _state_arrays(self):
        ids, x, v, m, r = self._arrays()
        e = self.escaped
        esc = {"id": np.asarray(e["id"], np.int64), "t": np.asarray(e["t"], float), "m": np.asarray(e["m"], float),
               "r": np.asarray(e["r"], float), "x": np.asarray(e["x"], float).reshape(-1, 3),
               "v": np.asarray(e["v"], float).reshape(-1, 3), "distance": np.asarray(e["distance"], float)}
        mer = {"t": np.asarray(self.merges["t"], float), "survivor": np.asarray(self.merges["survivor"], np.int64),
               "absorbed": np.asarray(self.merges["absorbed"], np.int64)}
        hist = {k: np.asarray(v_) for k, v_ in self.history.items()}
        return (ids, x, v, m, r), esc, mer, hist

    def write_checkpoint(self, path=None) -> None:
        """Write the full state to ``path`` (default: the run's checkpoint) atomically."""
        import h5py

        path = Path(path or self.checkpoint)
        (ids, x, v, m, r), esc, mer, hist = self._state_arrays()
        tmp = path.with_name(path.name + ".tmp")
        with h5py.File(tmp, "w") as f:
            f.attrs.update({"format": CHECKPOINT_FORMAT, "t": self.t, "step": self.step, "dt": self.dt,
                            "rand_seed": int(self.sim.rand_seed), "last_merge_t": self.last_merge_t,
                            "checked_step": self.checked_step, "merges_seen": self._merges_seen,
                            "wall": self.wall_before + (time.perf_counter() - self._wall0),
                            "root_size": self.root_size, "settings": json.dumps(self.settings.to_dict()),
                            "R_pb": self.R_pb, "total_mass": m.sum() + self.ballistic["m"].sum() + esc["m"].sum(),
                            "n_bounces": self.n_bounces})
            for k, a in (("id", ids), ("x", x), ("v", v), ("m", m), ("r", self._raw[:, 10].copy())):
                f.create_dataset(f"rebound/{k}", data=a)  # r: collision radii
            f.create_dataset("true_r", data=self.true_r)
            if self.spin is not None:
                f.create_dataset("spin", data=self.spin)
            f.create_dataset("exempt/a", data=self._exempt[0])
            f.create_dataset("exempt/b", data=self._exempt[1])
            for k, a in self.ballistic.items():
                f.create_dataset(f"ballistic/{k}", data=a)
            for k, a in esc.items():
                f.create_dataset(f"escaped/{k}", data=a)
            for k, a in mer.items():
                f.create_dataset(f"merges/{k}", data=a)
            for k, a in hist.items():
                f.create_dataset(f"history/{k}", data=a)
        os.replace(tmp, path)

    @classmethod
    def resume(cls, checkpoint, settings: ReaccumulationSettings | None = None, *, progress: bool = False):
        """Restart a run from its checkpoint. ``settings`` (default: those stored) must agree with
        the stored ones on everything but the checkpoint cadence."""
        import h5py

        from breakups.inputs import open_hdf5

        checkpoint = Path(checkpoint)
        with open_hdf5(checkpoint, "a reaccumulation checkpoint") as f:
            if f.attrs.get("format") != CHECKPOINT_FORMAT:
                raise ValueError(f"{checkpoint} is not a reaccumulation checkpoint")
            stored = ReaccumulationSettings.from_dict(json.loads(f.attrs["settings"]))
            if settings is None:
                settings = stored
            elif settings.physics_key() != stored.physics_key():
                diff = {k: (stored.physics_key()[k], v) for k, v in settings.physics_key().items()
                        if stored.physics_key()[k] != v}
                raise ValueError(f"{checkpoint}: settings differ from the checkpoint's (stored, given): {diff}")
            groups = {g: {k: f[g][k][()] for k in f[g]} for g in ("rebound", "ballistic", "escaped", "merges", "history")}
            a = dict(f.attrs)
        run = cls.__new__(cls)
        run._setup(settings, float(a["R_pb"]), float(a["total_mass"]), checkpoint, progress)
        run.t, run.step, run.dt = float(a["t"]), int(a["step"]), float(a["dt"])
        run.rand_seed, run.last_merge_t = int(a["rand_seed"]), float(a["last_merge_t"])
        run.checked_step, run.wall_before = int(a["checked_step"]), float(a["wall"])
        run._merges_seen = int(a["merges_seen"])
        with h5py.File(checkpoint, "r") as f:
            run.true_r = f["true_r"][()]
            if run._bounce:
                run.spin = f["spin"][()]
            run.n_bounces = int(a.get("n_bounces", 0))
            run._exempt = (f["exempt/a"][()].astype(np.int64), f["exempt/b"][()].astype(np.int64))
        run._exempt_key = _pair_key(*run._exempt)
        run.ballistic = groups["ballistic"]
        run.escaped = {k: arr.tolist() for k, arr in groups["escaped"].items()}
        run.merges = {k: arr.tolist() for k, arr in groups["merges"].items()}
        run.history = {k: arr.tolist() for k, arr in groups["history"].items()}
        reb = groups["rebound"]
        run._pending = (Bodies(reb["x"], reb["v"], reb["m"], reb["r"]), reb["id"], float(a["root_size"]))
        return run

    # -- main loop -----------------------------------------------------------------------------
    def run(self, *, stop_after_steps: int | None = None) -> ReaccumulationResult:
        """Integrate to ``settings.duration`` (or until a stop criterion) and return the result.

        ``stop_after_steps`` interrupts the run after that many further steps, as a kill would
        (the checkpoint holds the state of the last check); the returned result is partial."""
        from breakups.progress import Progress

        s = self.settings
        self._wall0 = time.perf_counter()
        if self.sim is None:
            bodies, ids, root = self._pending
            self._build(ids, bodies.x, bodies.v, bodies.m, bodies.r, root_size=root)
            _, x, _, m, _ = self._arrays()
            self._set_profile(x, m)
            if root is None:  # a new run (a resumed one has its collision radii and exemptions)
                self._exempt_from_contacts()
                self._shrink()
        last_ckpt = time.perf_counter()
        done_here = 0
        bar = Progress(total=s.duration, label="reaccumulate", unit="s", start=self.t, count="steps",
                       enabled=self.progress)
        try:
            while True:
                finished = self.t >= s.duration * (1.0 - 1e-12)
                if self.step % s.check_interval == 0 or finished:
                    if self.checked_step != self.step:
                        self._check()
                        self._record()
                        if self.checkpoint is not None and time.perf_counter() - last_ckpt > s.checkpoint_interval:
                            self.write_checkpoint()
                            last_ckpt = time.perf_counter()
                    reason = self._stop_reason()
                    if reason:
                        break
                    self.dt = s.step_at(self.t)
                    bar.update(self.t, steps=done_here,
                               info=f"N={self.sim.N}+{self.ballistic['id'].size} "
                                    f"escaped={len(self.escaped['id'])} merges={len(self.merges['t'])}")
                if stop_after_steps is not None and done_here >= stop_after_steps:
                    bar.close()
                    return self._result("interrupted")
                dt = min(self.dt, s.duration - self.t)
                if self._exempt[0].size and self.checked_step != self.step:
                    self._shrink()  # exempt pairs stay apart for this one step
                if self.sim.N:
                    self.sim.dt = dt
                    self.sim.steps(1)
                    self._refresh()
                self.t += dt
                self.sim.t = self.t
                if self.ballistic["id"].size:
                    self._ballistic_step(dt)
                self.step += 1
                done_here += 1
        finally:
            bar.close()
        if self.checkpoint is not None:
            self.write_checkpoint()
        return self._result(reason)

    def _stop_reason(self) -> str:
        s = self.settings
        n_left = self.sim.N + self.ballistic["id"].size
        if self.t >= s.duration * (1.0 - 1e-12):
            return "duration"
        if n_left == 0:
            return "no body left"
        if n_left == 1:
            return "one body left"
        if s.quiet_time is not None and self.t - self.last_merge_t >= s.quiet_time:
            return "merging ceased"
        return ""

    def _record(self):
        h = self.history
        h["step"].append(self.step)
        h["t"].append(self.t)
        h["dt"].append(self.dt)
        h["n_rebound"].append(self.sim.N)
        h["n_ballistic"].append(int(self.ballistic["id"].size))
        h["n_escaped"].append(len(self.escaped["id"]))
        h["n_merges"].append(len(self.merges["t"]))
        h["wall"].append(self.wall_before + time.perf_counter() - self._wall0)

    def _result(self, reason) -> ReaccumulationResult:
        (ids, x, v, m, r), esc, mer, hist = self._state_arrays()
        b = self.ballistic
        bodies = Bodies(np.concatenate([x, b["x"]]), np.concatenate([v, b["v"]]), np.concatenate([m, b["m"]]),
                        np.concatenate([r, b["r"]]))
        return ReaccumulationResult(bodies, np.concatenate([ids, b["id"]]).astype(np.int64), esc, mer, self.t,
                                    self.step, reason, self.wall_before + time.perf_counter() - self._wall0, hist,
                                    self.settings, self.cutoff, self.R_pb, self.v_esc, self.n_bounces)


def reaccumulate(bodies: Bodies, settings: ReaccumulationSettings = ReaccumulationSettings(), *,
                 checkpoint=None, resume: bool = False, progress: bool = False) -> ReaccumulationResult:
    """Run the reaccumulation of ``bodies`` (resuming from ``checkpoint`` if ``resume`` and it exists)."""
    if resume and checkpoint is not None and Path(checkpoint).exists():
        return Reaccumulation.resume(checkpoint, settings, progress=progress).run()
    return Reaccumulation(bodies, settings, checkpoint=checkpoint, progress=progress).run()
