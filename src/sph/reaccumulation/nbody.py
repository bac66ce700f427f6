"""Gravitational reaccumulation of the handed-off spheres on REBOUND (Section 2.3).

The only module of the project that imports rebound. Leapfrog, tree gravity (Eq. 13; opening
angle 0.5 by default), collision search along the straight-line trajectories of each step
(``linetree``) and perfect merging (mass, momentum and volume conserved; the merged body at
the centre of mass), in SI units (G = 6.674e-11). Defaults are the paper's: dt = 5 s and
50,000 steps (the run lasts ``dt * n_steps`` of simulated time).

:class:`Reaccumulation` drives the run; the reaccumulation room holds its parts:

* :mod:`~sph.reaccumulation.settings`: :class:`ReaccumulationSettings`, the numerics.
* :mod:`~sph.reaccumulation.collisions`: what a contact does, ``collision_model`` "merge"
  (the paper's perfect sticking) or "merge_or_bounce" (OpenSPH's), with the bodies' spins.
* :mod:`~sph.reaccumulation.exemptions`: pairs overlapping at the start that the contact
  rule lets pass, and the collision radii that keep REBOUND from reporting them every step.
* :mod:`~sph.reaccumulation.escape`: escapers (removed at the cut-off radius for the
  ``escaped`` table) and ballistic bodies (fast outgoing ones integrated outside REBOUND).
* :mod:`~sph.reaccumulation.checkpoint`: the HDF5 checkpoint a run resumes from bit for bit.

Here: REBOUND's particle array as a numpy view (the ids in the ``ap`` slot), the REBOUND
collision callback, the checks every ``check_interval`` steps (escapers, ballistic
transfers, the tree box, the exemption list), the main loop and the result. The tree box
(``root_size``, centred on the origin) is sized to the cut-off radius plus the largest drift
between checks, and the simulation is rebuilt with a larger box before a bound body could
leave it.

Cheaper settings ("model only what the scene needs"; see docs/performance.md for their
measured effect): ``dt_max`` (the step grows as dt * t / dt_growth_time up to dt_max once the
cloud has expanded), ``quiet_time`` (stop when no merger happened for that long) and a
smaller ``cutoff_factor`` (drop unbound outgoing bodies sooner).
"""
from __future__ import annotations

import ctypes
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rebound

from sph.handoff.bodies import Bodies
from sph.reaccumulation.checkpoint import CHECKPOINT_FORMAT, read_checkpoint, table_arrays, write_checkpoint
from sph.reaccumulation.collisions import _encounter, _merge_bodies, _merge_into, _merged_spin
from sph.reaccumulation.escape import (_ballistic_contacts, add_ballistic, ballistic_drift, ballistic_transfers,
                                       mass_profile, rebound_escapers, record_escape)
from sph.reaccumulation.exemptions import (_pair_key, exempt_pair_passes, inherit, initial_exemptions,
                                           is_exempt, update_exemptions)
from sph.reaccumulation.settings import COLLISION_MODELS, ReaccumulationSettings

# the names this module held before the split, kept importable from here
__all__ = ["CHECKPOINT_FORMAT", "COLLISION_MODELS", "Reaccumulation", "ReaccumulationResult",
           "ReaccumulationSettings", "reaccumulate"]

# Layout of struct reb_particle in REBOUND 5.2 (14 doubles): x y z vx vy vz ax ay az m r name ap sim.
_PSIZE = ctypes.sizeof(rebound.Particle) // 8
_COL = {"x": rebound.Particle.x.offset // 8, "vx": rebound.Particle.vx.offset // 8,
        "m": rebound.Particle.m.offset // 8, "r": rebound.Particle.r.offset // 8,
        "ap": rebound.Particle.ap.offset // 8}
if ctypes.sizeof(rebound.Particle) % 8 or _COL != {"x": 0, "vx": 3, "m": 9, "r": 10, "ap": 12}:
    raise ImportError(f"sph.reaccumulation.nbody expects the REBOUND 5.2 particle layout, found {_COL} "
                      f"(rebound {rebound.__version__})")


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
# REBOUND adapter


def _raw_view(sim) -> np.ndarray:
    """The particle array of ``sim`` as a writable float64 (N, 14) view (no copy)."""
    n = sim.N
    if n == 0:
        return np.empty((0, _PSIZE))
    addr = ctypes.addressof(sim._particles.contents)
    buf = (ctypes.c_double * (n * _PSIZE)).from_address(addr)
    return np.frombuffer(buf, dtype=np.float64).reshape(n, _PSIZE)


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
        self._exempt = (np.empty(0, np.int64), np.empty(0, np.int64))  # id pairs (sph.reaccumulation.exemptions)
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
        """A new run's exemption list (:func:`~sph.reaccumulation.exemptions.initial_exemptions`)."""
        ids, x, v, m, rt = self._arrays()
        self._exempt, self._exempt_key = initial_exemptions(ids, x, v, m, rt, self._rule, self.settings.G)

    def _shrink(self):
        """Update the exemption list and set the collision radii for the coming step: the true
        radius, except for bodies in exempt pairs that pass
        (:func:`~sph.reaccumulation.exemptions.update_exemptions`)."""
        ids, x, v, m, rt = self._arrays()
        rc = rt.copy()
        self._exempt, self._exempt_key = update_exemptions(
            self._exempt, self._exempt_key, self.merges, self._merges_seen, self.true_r.size, ids, x, v, m, rt,
            self._rule, self.settings.G, self.settings.step_at(self.t), rc)
        self._merges_seen = len(self.merges["t"])
        self._lineage = {}
        self._raw[:, 10] = rc

    def _resolve(self, sim_pointer, c):
        """REBOUND collision callback: perfect merging into the more massive body (plain Python
        floats: this runs once per pair found, up to ~1e5 times a step)."""
        raw = self._raw
        i, j = c.p1, c.p2
        ui, uj = self._raw_u.item(i, 12), self._raw_u.item(j, 12)
        tr = self.true_r
        if self._exempt_key.size and is_exempt(self._exempt_key, self._lineage, ui, uj):
            if exempt_pair_passes(raw, i, j, self._rule, self.settings.G):
                return 0  # an exempt pair passing through itself
            spin = _merged_spin(raw, self.spin, i, j, ui, uj) if self._bounce else None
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
            inherit(self._lineage, us, ua)
        tr[us] = np.cbrt(tr[us] ** 3 + tr[ua] ** 3)
        _merge_into(raw, s, raw[a, 9], raw[a, 0:3].copy(), raw[a, 3:6].copy(), raw[a, 10])
        raw[s, 10] = tr[us]  # a merged body collides with its true radius
        return 2 if a == j else 1

    def _log_merge(self, t, survivor, absorbed):
        self.merges["t"].append(t)
        self.merges["survivor"].append(survivor)
        self.merges["absorbed"].append(absorbed)
        self.last_merge_t = t

    def _set_profile(self, x, m):
        """Mass profile M(<r) about the barycentre of the REBOUND bodies (for ballistic bodies)."""
        self._profile = mass_profile(x, m)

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
            esc, fast, d = rebound_escapers(x, v, m, r, self.ballistic, self.cutoff, self.v_ballistic, s.G)
            if np.any(esc):
                record_escape(self.escaped, self.t, ids[esc], x[esc], v[esc], m[esc], r[esc], d[esc])
            if np.any(fast):
                add_ballistic(self.ballistic, ids[fast], x[fast], v[fast], m[fast], r[fast])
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

    def _check_ballistic(self):
        """Ballistic bodies beyond the cut-off escape; any that turned bound or inward-moving
        return to REBOUND (:func:`~sph.reaccumulation.escape.ballistic_transfers`)."""
        b = self.ballistic
        _, x, v, m, r = self._arrays()
        esc, back, d = ballistic_transfers(b, self._profile, x, v, m, r, self.cutoff, 0.45 * self.root_size,
                                           self.settings.G)
        if np.any(esc):
            record_escape(self.escaped, self.t, b["id"][esc], b["x"][esc], b["v"][esc], b["m"][esc], b["r"][esc],
                          d[esc])
        if np.any(back):
            self._add(b["id"][back], b["x"][back], b["v"][back], b["m"][back], b["r"][back])
        if np.any(esc | back):
            for k in b:
                b[k] = b[k][~(esc | back)]

    # -- ballistic bodies ----------------------------------------------------------------------
    def _ballistic_step(self, dt):
        """Kick-drift-kick of the ballistic bodies in the monopole field of the REBOUND bodies,
        then their contacts along the step's straight segments, merged earliest first."""
        b = self.ballistic
        x0 = ballistic_drift(b, self._profile, dt, self.settings.G)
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
            _merge_bodies(b, s_, a)
            self.true_r[int(b["id"][s_])] = b["r"][s_]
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
        return self._arrays(), *table_arrays(self.escaped, self.merges, self.history)

    def write_checkpoint(self, path=None) -> None:
        """Write the full state to ``path`` (default: the run's checkpoint) atomically
        (:mod:`~sph.reaccumulation.checkpoint`)."""
        path = Path(path or self.checkpoint)
        (ids, x, v, m, r), esc, mer, hist = self._state_arrays()
        attrs = {"t": self.t, "step": self.step, "dt": self.dt,
                 "rand_seed": int(self.sim.rand_seed), "last_merge_t": self.last_merge_t,
                 "checked_step": self.checked_step, "merges_seen": self._merges_seen,
                 "wall": self.wall_before + (time.perf_counter() - self._wall0),
                 "root_size": self.root_size, "settings": json.dumps(self.settings.to_dict()),
                 "R_pb": self.R_pb, "total_mass": m.sum() + self.ballistic["m"].sum() + esc["m"].sum(),
                 "n_bounces": self.n_bounces}
        data = {}
        for k, a in (("id", ids), ("x", x), ("v", v), ("m", m), ("r", self._raw[:, 10].copy())):
            data[f"rebound/{k}"] = a  # r: collision radii
        data["true_r"] = self.true_r
        if self.spin is not None:
            data["spin"] = self.spin
        data["exempt/a"], data["exempt/b"] = self._exempt
        for group, arrays in (("ballistic", self.ballistic), ("escaped", esc), ("merges", mer), ("history", hist)):
            for k, a in arrays.items():
                data[f"{group}/{k}"] = a
        write_checkpoint(path, attrs, data)

    @classmethod
    def resume(cls, checkpoint, settings: ReaccumulationSettings | None = None, *, progress: bool = False):
        """Restart a run from its checkpoint. ``settings`` (default: those stored) must agree with
        the stored ones on everything but the checkpoint cadence."""
        checkpoint = Path(checkpoint)
        settings, a, groups, data = read_checkpoint(checkpoint, settings)
        run = cls.__new__(cls)
        run._setup(settings, float(a["R_pb"]), float(a["total_mass"]), checkpoint, progress)
        run.t, run.step, run.dt = float(a["t"]), int(a["step"]), float(a["dt"])
        run.rand_seed, run.last_merge_t = int(a["rand_seed"]), float(a["last_merge_t"])
        run.checked_step, run.wall_before = int(a["checked_step"]), float(a["wall"])
        run._merges_seen = int(a["merges_seen"])
        run.true_r = data["true_r"]
        if run._bounce:
            run.spin = data["spin"]
        run.n_bounces = int(a.get("n_bounces", 0))
        run._exempt = (data["exempt/a"].astype(np.int64), data["exempt/b"].astype(np.int64))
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
                    if reason:  # the last line of the bar says why the run ended where it did
                        bar.update(self.t, steps=done_here,
                                   info="done" if reason == "duration" else f"stopped early: {reason}")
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
