"""Hand-off of SPH particles to solid spheres (Sevecek et al. 2017, Section 2.2).

Every SPH particle becomes a sphere of radius R = (3 m / 4 pi rho)^(1/3) (Eq. 12) with the
particle's position, velocity and mass, in the barycentric frame. Particles whose specific
internal energy exceeds the vaporisation energy are booked separately (:class:`Vapour`), not
silently dropped. The paper's three hand-off conditions are measured on the state and
reported; a :class:`HandoffWarning` is issued for each one that does not hold.

On a lattice, equal-volume spheres of neighbours overlap (2R = 1.105 spacing for HCP), so an
intact body touches itself everywhere. Those initial contacts are resolved here in one pass
with the perfect-merging rule of the N-body phase (mass, momentum and volume conserved; the
merged body sits at the centre of mass): the connected components of the contact graph are
merged, and the pass is repeated on the merged bodies until no pair is in contact
(:func:`merge_contacts`). Which overlapping pairs are "in contact" is the contact rule
(:func:`contact_pairs`): ``"mutual"`` (default) merges only pairs bound to each other
(relative speed below their mutual escape speed); ``"bound"`` also merges overlapping pairs
that approach; ``"approaching"`` merges only the overlapping pairs that approach, whatever their
speed, and ignores receding ones even when bound (pkdgrav's collision prediction, which
tests approaching pairs only); ``"overlap"`` merges every overlap, as REBOUND's linetree search with its
built-in merging does. On real SPH output at t = 10 s the damaged target is still one
contiguous lattice whose neighbours approach and recede at m/s in compression waves: under
"bound" or "overlap" it percolates into a single body (M_lr = 0.995 M_tot for a
Q/Q*_D = 1.6 impact at N = 1e4), under "mutual" the fragments separate and reaccumulate
(M_lr/M_pb = 0.43 at N = 1e4; Eq. 23 gives 0.38): see docs/performance.md. After the
hand-off no pair that the rule merges is left in contact, which REBOUND's trajectory-based
collision search would otherwise resolve one pair at a time (140-250 s for the first step
of a touching 1e5 cloud); the overlapping pairs the rule lets pass are the N-body phase's
exempt pairs (:mod:`sph.reaccumulation.exemptions`).

The input is a ``ParticleState`` (``sph.fragmentation.state``): x (N, 3), v (N, 3), m, rho, u, h, p, cs,
S (N, 6), damage, body (0 target, 1 impactor), t. Any object with those attributes works.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from breakups.settings import Settings, choice, flag, number
from fits.units import positive

from sph.handoff.bodies import G_SI, Bodies, sphere_radius
from sph.handoff.contacts import CONTACT_RULES, merge_contacts

#: Energy of complete vaporisation of basalt, u_cv of Table 1 [J/kg].
BASALT_U_CV = 1.82e7


class HandoffWarning(UserWarning):
    """A hand-off condition of Section 2.2 does not hold (or could not be checked)."""


# ---------------------------------------------------------------------------------------------
# Data


@dataclass
class Vapour:
    """SPH particles above the vaporisation energy, booked apart from the spheres.

    ``index`` are the particles' indices in the SPH state; x, v are in the hand-off frame.
    """

    index: np.ndarray
    m: np.ndarray
    x: np.ndarray
    v: np.ndarray
    u: np.ndarray
    body: np.ndarray

    @property
    def total_mass(self) -> float:
        return float(self.m.sum())


@dataclass(frozen=True)
class HandoffCondition:
    """One condition of Section 2.2: the measured ``value``, the ``threshold`` it is held to and
    whether it holds (``satisfied`` None when it could not be checked)."""

    name: str
    value: float
    threshold: float
    satisfied: bool | None
    detail: str

    def __post_init__(self):
        object.__setattr__(self, "value", float(self.value))
        object.__setattr__(self, "threshold", float(self.threshold))
        if self.satisfied is not None:
            object.__setattr__(self, "satisfied", bool(self.satisfied))


@dataclass(frozen=True)
class HandoffSettings(Settings):
    """Options of the hand-off.

    vaporisation_energy
        Particles with u > this [J/kg] are vapour (default u_cv of basalt, Table 1).
    frame
        ``"bodies"``: the barycentre of the condensed particles (the spheres) is the origin and
        at rest (default; the N-body system then has zero momentum); ``"all"``: the barycentre
        of every SPH particle, vapour included.
    merge_contacts, contact_rule
        Resolve the initial contacts in one pass (default True) under ``contact_rule``
        (:func:`contact_pairs`: "mutual", the default, "bound" or "overlap"); the N-body phase must use
        the same rule. Without it every contact is left for the N-body code.
    crossing_times
        Condition 1 asks t_handoff >= crossing_times * D_pb / c_s (2 in the paper).
    damage_tolerance
        Condition 2: the mass-weighted mean damage of the target may still grow by at most this
        much over another t_handoff, extrapolated from the previous snapshot (default 0.01).
    pressure_fraction, pressure_quantile
        Condition 3: the particle speed a remaining pressure wave carries, |P| / (rho c_s), at
        the given mass-weighted quantile, must be below pressure_fraction * v_esc.
    """

    TABLE: ClassVar[str] = "handoff"

    vaporisation_energy: float = number(BASALT_U_CV, "J/kg", low=0.0, low_open=True)
    frame: str = choice("bodies", ("bodies", "all"))
    merge_contacts: bool = flag(True)
    contact_rule: str = choice("mutual", CONTACT_RULES)
    crossing_times: float = number(2.0, low=0.0, low_open=True)
    damage_tolerance: float = number(0.01, low=0.0, low_open=True)
    pressure_fraction: float = number(0.1, low=0.0, low_open=True)
    pressure_quantile: float = number(0.99, low=0.0, high=1.0)


@dataclass
class HandoffResult:
    """The spheres handed to the N-body phase and what the hand-off measured.

    ``particle_body[i]`` is the index in ``bodies`` of the sphere SPH particle i ended in
    (-1 for vapour). ``frame_x``, ``frame_v`` are the barycentre subtracted from the SPH frame.
    """

    bodies: Bodies
    particle_body: np.ndarray
    vapour: Vapour
    frame_x: np.ndarray
    frame_v: np.ndarray
    t_handoff: float
    conditions: list[HandoffCondition]
    n_spheres: int
    contact_rounds: int
    parent: dict = field(default_factory=dict)

    def summary(self) -> str:
        lines = [f"hand-off at t = {self.t_handoff:g} s: {self.n_spheres} spheres -> {len(self.bodies)} bodies "
                 f"after {self.contact_rounds} contact-merging round(s); {self.vapour.index.size} vaporised particles "
                 f"({self.vapour.total_mass:.3e} kg)"]
        for c in self.conditions:
            state = {True: "ok", False: "NOT MET", None: "unchecked"}[c.satisfied]
            lines.append(f"  [{state}] {c.name}: {c.detail}")
        return "\n".join(lines)


# ---------------------------------------------------------------------------------------------


# ---------------------------------------------------------------------------------------------
# Hand-off


def _parent_body(state, target, D_pb, sound_speed, G):
    m, rho = np.asarray(state.m, float), np.asarray(state.rho, float)
    M_pb = float(m[target].sum())
    if D_pb is None:
        D_pb = float(np.cbrt(6.0 / np.pi * np.sum(m[target] / rho[target])))
    D_pb = positive(D_pb, "m", "D_pb")
    if sound_speed is None:
        sound_speed = float(np.median(np.asarray(state.cs, float)[target]))
    sound_speed = positive(sound_speed, "m/s", "sound_speed")
    R = 0.5 * D_pb
    v_esc = math.sqrt(2.0 * G * M_pb / R)
    g = G * M_pb / R ** 2
    return {"M_pb": M_pb, "D_pb": D_pb, "sound_speed": sound_speed, "v_esc": v_esc, "g": g}


def handoff_conditions(state, settings: HandoffSettings = HandoffSettings(), *, previous=None,
                       D_pb=None, sound_speed=None, G: float = G_SI, vapour_mask=None):
    """Measure the three hand-off conditions of Section 2.2 (and the upper time limit).

    1. t >= crossing_times * D_pb / c_s (shock and rarefaction have crossed the target);
    2. damage no longer grows: from ``previous`` (an earlier state of the same run), the
       mass-weighted mean damage of the target, extrapolated over another t, must not grow by
       more than ``damage_tolerance``; a target damaged through (>= 99.9 % of its mass at
       D >= 0.999) cannot grow and passes without ``previous``; otherwise unchecked;
    3. the pressure has relaxed: the mass-weighted ``pressure_quantile`` of |P| / (rho c_s) is
       below ``pressure_fraction`` * v_esc, with P the damaged pressure ((1 - D) P in tension)
       that drives the accelerations.
    Upper limit: t must stay well below v_esc / g (about 1e3 s for D_pb = 10 km); t above
    0.1 v_esc / g is reported as not met.

    ``D_pb`` [m] defaults to the diameter of the target's volume sum(m/rho); ``sound_speed``
    [m/s] to the median sound speed of the target particles. Returns (conditions, parent),
    where parent holds M_pb, D_pb, sound_speed, v_esc and g.
    """
    body = np.asarray(state.body)
    target = body == 0
    if not np.any(target):
        raise ValueError("the state has no target particles (body == 0)")
    t = float(state.t)
    par = _parent_body(state, target, D_pb, sound_speed, G)
    conds = []
    t_min = settings.crossing_times * par["D_pb"] / par["sound_speed"]
    conds.append(HandoffCondition(
        "sound crossing", t, t_min, t >= t_min,
        f"t_handoff = {t:.3g} s vs {settings.crossing_times:g} D_pb/c_s = {t_min:.3g} s "
        f"(c_s = {par['sound_speed']:.4g} m/s)"))

    m = np.asarray(state.m, float)
    dmg = np.clip(np.asarray(state.damage, float), 0.0, 1.0)
    mean_d = float(np.sum(m[target] * dmg[target]) / np.sum(m[target]))
    through = float(np.sum(m[target][dmg[target] >= 0.999]) / np.sum(m[target]))
    if previous is not None and float(previous.t) < t:
        pd = np.clip(np.asarray(previous.damage, float), 0.0, 1.0)
        pm = np.asarray(previous.m, float)
        ptarget = np.asarray(previous.body) == 0
        prev_d = float(np.sum(pm[ptarget] * pd[ptarget]) / np.sum(pm[ptarget]))
        growth = (mean_d - prev_d) / (t - float(previous.t)) * t
        conds.append(HandoffCondition(
            "damage saturated", growth, settings.damage_tolerance, growth <= settings.damage_tolerance,
            f"mean target damage {mean_d:.4f} (was {prev_d:.4f} at t = {float(previous.t):.3g} s): "
            f"growth over another t_handoff {growth:.3g} vs tolerance {settings.damage_tolerance:g}"))
    elif through >= 0.999:
        conds.append(HandoffCondition(
            "damage saturated", 0.0, settings.damage_tolerance, True,
            f"{100 * through:.2f} % of the target mass is fully damaged: damage cannot grow"))
    else:
        conds.append(HandoffCondition(
            "damage saturated", float("nan"), settings.damage_tolerance, None,
            f"mean target damage {mean_d:.4f}; no earlier snapshot given, growth not measured"))

    keep = np.ones(m.shape[0], bool) if vapour_mask is None else ~vapour_mask
    # the pressure the accelerations see: damage removes tension, (1 - D) P for P < 0
    # (sph.fragmentation.rheology.damaged_stress); a fully damaged body in tension exerts no force
    P = np.asarray(state.p, float)
    p = np.abs(np.where(P < 0.0, (1.0 - dmg) * P, P))[keep]
    rho = np.asarray(state.rho, float)[keep]
    cs = np.maximum(np.asarray(state.cs, float)[keep], 1e-30)
    dv = p / (rho * cs)
    q = _weighted_quantile(dv, m[keep], settings.pressure_quantile) if dv.size else 0.0
    limit = settings.pressure_fraction * par["v_esc"]
    conds.append(HandoffCondition(
        "pressure relaxed", q, limit, q <= limit,
        f"{100 * settings.pressure_quantile:g} % quantile of |P|/(rho c_s) = {q:.3g} m/s vs "
        f"{settings.pressure_fraction:g} v_esc = {limit:.3g} m/s"))

    t_up = par["v_esc"] / par["g"]
    conds.append(HandoffCondition(
        "before gravity matters", t, 0.1 * t_up, t <= 0.1 * t_up,
        f"t_handoff = {t:.3g} s vs v_esc/g = {t_up:.3g} s (must be much shorter)"))
    return conds, par


def _weighted_quantile(values, weights, q):
    order = np.argsort(values)
    cw = np.cumsum(weights[order])
    k = int(np.searchsorted(cw, q * cw[-1]))
    return float(values[order][min(k, values.size - 1)])


def handoff(state, settings: HandoffSettings = HandoffSettings(), *, previous=None, D_pb=None,
            sound_speed=None, G: float = G_SI, warn: bool = True) -> HandoffResult:
    """Turn an SPH state into solid spheres for the N-body phase (Section 2.2).

    Vaporised particles (u > vaporisation_energy) are booked in ``result.vapour``; the others
    become spheres of Eq. (12) radius in the barycentric frame (see :class:`HandoffSettings`),
    whose initial contacts are then merged in one pass (:func:`merge_contacts`). The hand-off
    conditions are measured (:func:`handoff_conditions`) and a :class:`HandoffWarning` names
    each one that does not hold.
    """
    x = np.asarray(state.x, np.float64)
    v = np.asarray(state.v, np.float64)
    m = np.asarray(state.m, np.float64)
    rho = np.asarray(state.rho, np.float64)
    u = np.asarray(state.u, np.float64)
    body = np.asarray(state.body)
    n = m.shape[0]
    if x.shape != (n, 3) or v.shape != (n, 3) or rho.shape != (n,) or u.shape != (n,):
        raise ValueError("state arrays have inconsistent shapes")
    bad = ~(np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(v), axis=1) & np.isfinite(m) & np.isfinite(rho)
            & np.isfinite(u) & (m > 0) & (rho > 0))
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"state at t = {float(state.t):g} s: particle {i} has a non-finite or non-positive "
                         f"quantity (x={x[i]}, v={v[i]}, m={m[i]}, rho={rho[i]}, u={u[i]}); {bad.sum()} such particles")
    vap = u > settings.vaporisation_energy
    cond = ~vap
    if not np.any(cond):
        raise ValueError("every particle is above the vaporisation energy: nothing to hand off")
    conds, parent = handoff_conditions(state, settings, previous=previous, D_pb=D_pb, sound_speed=sound_speed,
                                       G=G, vapour_mask=vap)
    sel = cond if settings.frame == "bodies" else np.ones(n, bool)
    M = m[sel].sum()
    fx = (m[sel, None] * x[sel]).sum(axis=0) / M
    fv = (m[sel, None] * v[sel]).sum(axis=0) / M
    spheres = Bodies(x[cond] - fx, v[cond] - fv, m[cond], sphere_radius(m[cond], rho[cond]))
    if settings.merge_contacts:
        merged, label, rounds = merge_contacts(spheres, settings.contact_rule, G)
    else:
        merged, label, rounds = spheres, np.arange(len(spheres), dtype=np.int64), 0
    particle_body = np.full(n, -1, np.int64)
    particle_body[cond] = label
    iv = np.flatnonzero(vap)
    vapour = Vapour(iv, m[iv], x[iv] - fx, v[iv] - fv, u[iv], body[iv])
    if warn:
        for c in conds:
            if c.satisfied is False:
                warnings.warn(f"hand-off condition '{c.name}' not met: {c.detail}", HandoffWarning, stacklevel=2)
            elif c.satisfied is None:
                warnings.warn(f"hand-off condition '{c.name}' not checked: {c.detail}", HandoffWarning, stacklevel=2)
    return HandoffResult(merged, particle_body, vapour, fx, fv, float(state.t), conds, int(cond.sum()), rounds,
                         parent)


# ---------------------------------------------------------------------------------------------
# Storage


def write_handoff(path, result: HandoffResult, settings: HandoffSettings | None = None) -> None:
    """Write a :class:`HandoffResult` to an HDF5 file, atomically."""
    import json
    import os
    from pathlib import Path

    import h5py

    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with h5py.File(tmp, "w") as f:
        f.attrs["format"] = "asteroid-breakups hand-off"
        for k in ("x", "v", "m", "r"):
            f.create_dataset(f"bodies/{k}", data=getattr(result.bodies, k))
        f.create_dataset("particle_body", data=result.particle_body)
        for k in ("index", "m", "x", "v", "u", "body"):
            f.create_dataset(f"vapour/{k}", data=getattr(result.vapour, k))
        f.attrs["frame_x"] = result.frame_x
        f.attrs["frame_v"] = result.frame_v
        f.attrs["t_handoff"] = result.t_handoff
        f.attrs["n_spheres"] = result.n_spheres
        f.attrs["contact_rounds"] = result.contact_rounds
        f.attrs["parent"] = json.dumps(result.parent)
        f.attrs["conditions"] = json.dumps([c.__dict__ for c in result.conditions])
        if settings is not None:
            f.attrs["settings"] = json.dumps(settings.__dict__)
    os.replace(tmp, path)


def read_handoff(path) -> HandoffResult:
    """Read a :class:`HandoffResult` written by :func:`write_handoff`."""
    import json

    from breakups.inputs import open_hdf5

    with open_hdf5(path, "a hand-off file") as f:
        if f.attrs.get("format") != "asteroid-breakups hand-off":
            raise ValueError(f"{path} is not a hand-off file")
        b = Bodies(*(f[f"bodies/{k}"][()] for k in ("x", "v", "m", "r")))
        vap = Vapour(*(f[f"vapour/{k}"][()] for k in ("index", "m", "x", "v", "u", "body")))
        conds = [HandoffCondition(**c) for c in json.loads(f.attrs["conditions"])]
        return HandoffResult(b, f["particle_body"][()], vap, np.asarray(f.attrs["frame_x"]),
                             np.asarray(f.attrs["frame_v"]), float(f.attrs["t_handoff"]), conds,
                             int(f.attrs["n_spheres"]), int(f.attrs["contact_rounds"]), json.loads(f.attrs["parent"]))
