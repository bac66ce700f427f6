r"""Time integration of the fragmentation phase: predictor-corrector with step control.

Scheme (one derivative evaluation per step, as in SPH5 and OpenSPH). With the
derivatives d_n from the previous evaluation:

* predict  x_p = x + v dt + a_n dt^2 / 2,  v_p = v + a_n dt,  q_p = q + dq_n dt
  (q = rho, u, h, S, D^(1/3)); plastic return and damage limits on q_p;
* evaluate the derivatives d_p at the predicted state (neighbour search included);
* correct  x = x_p + (a_p - a_n) dt^2 / 6,  v = v_p + (a_p - a_n) dt / 2,
  q = q_p + (dq_p - dq_n) dt / 2 (i.e. trapezoidal v and q, and x with a linear
  in time); plastic return and damage limits again; d_n <- d_p.

Step size (``Numerics``): the minimum over particles and enabled criteria of

* Courant: C h_i / (c_i + 1.2 (alpha_AV c_i + beta_AV max_j |mu_ij|)), c_i the
  signal speed (longitudinal speed sqrt(c_s^2 + 4 mu (1 - D) / (3 rho)) with
  strength, c_s without). **C = 1 means that the signal crosses one smoothing
  length h (half the kernel support) per step**; the paper's Table 1 uses C = 1.
* derivative criteria k (|q_i| + floor_q) / |dq_i/dt| for rho, u, the von Mises
  norm of S and D^(1/3), k = ``derivative_factor``.

clipped to ``dt_max`` and to the next output time. Every step records the limiting
criterion and particle (original index) in :attr:`Solver.history`.

Diagnostics every step: total mass, momentum, angular momentum (about the origin),
kinetic and internal energy (plus the potential energy of any extra
accelerations). A non-finite value, rho <= 0 or h <= 0 (in the rates, the new state, or the
state before a step, which a hook may have changed), a step below ``dt_min`` (the particle
limiting it is named) or a relative energy error above ``Numerics.energy_limit`` (the particle
whose energy changed most is named) stops the run with a :class:`SimulationError` naming time,
particle, quantity and criterion; nothing of the failed step is kept: the state, derivatives
and history are those of the last good step (:meth:`Solver.state`).

Gravity seam: ``accelerations`` is a list of objects with
``add_acceleration(x, m, h, acc)`` (add to acc in place, (N, 3)) and
``potential_energy(x, m, h) -> float``; each is called after the SPH forces in
every evaluation, with the arrays in the solver's internal (spatially sorted)
particle order. The fragmentation phase passes none (no self-gravity for
10 km targets, Section 2.1); a gravity solver for larger targets plugs in here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numba import njit, prange

import sph.fragmentation.artificial_stress as artificial_stress
import sph.fragmentation.equations as eq
from sph.fragmentation.config import Numerics, Physics
from sph.fragmentation.materials import Material
from sph.fragmentation.neighbours import NeighbourSearch, spatial_order
from sph.fragmentation.state import ParticleState

#: Names of the step criteria as stored in the history (codes are the indices).
CRITERION_NAMES = ("courant", "density", "energy", "stress", "damage", "dt_max", "output")
_QUANTITIES = ("position", "velocity", "density", "energy", "smoothing length",
               "deviatoric stress", "damage")
_RATES = ("acceleration", "density rate", "energy rate", "smoothing-length rate",
          "deviatoric stress rate", "damage rate")


class SimulationError(RuntimeError):
    """A run stopped because a value diverged; attributes say where and when."""

    def __init__(self, message, *, t, particle, quantity, criterion):
        super().__init__(message)
        self.t = t
        self.particle = particle
        self.quantity = quantity
        self.criterion = criterion


@dataclass
class StepInfo:
    """What happened in one step."""

    step: int
    t: float            # time after the step [s]
    dt: float           # step size [s]
    criterion: str      # which criterion limited dt
    particle: int       # which particle (original index; -1 if none)
    neighbours: float   # mean number of neighbours in the evaluation


# ---------------------------------------------------------------- numba helpers
@njit(parallel=True, cache=True)
def _predict_x(dt, x, v, a, xp, vp):
    h2 = 0.5 * dt * dt
    for i in prange(x.shape[0]):
        for c in range(3):
            xp[i, c] = x[i, c] + v[i, c] * dt + a[i, c] * h2
            vp[i, c] = v[i, c] + a[i, c] * dt


@njit(parallel=True, cache=True)
def _predict_q(dt, q, dq, qp):
    for i in prange(q.shape[0]):
        qp[i] = q[i] + dq[i] * dt


@njit(parallel=True, cache=True)
def _correct_x(dt, xp, vp, a_old, a_new):
    c2 = dt * dt / 6.0
    c1 = 0.5 * dt
    for i in prange(xp.shape[0]):
        for c in range(3):
            d = a_new[i, c] - a_old[i, c]
            xp[i, c] += d * c2
            vp[i, c] += d * c1


@njit(parallel=True, cache=True)
def _correct_q(dt, qp, dq_old, dq_new):
    c1 = 0.5 * dt
    for i in prange(qp.shape[0]):
        qp[i] += (dq_new[i] - dq_old[i]) * c1


@njit(parallel=True, cache=True)
def _correct_from(dt, q, qp, dq_old, dq_new):
    """Trapezoidal corrector from the old state, qp = q + dt (dq_old + dq_new) / 2: for a
    clipped quantity (damage), whose predicted value may have been cut at its cap, so that the
    corrector cannot take back more than the predictor added (irreversible damage)."""
    c1 = 0.5 * dt
    for i in prange(qp.shape[0]):
        qp[i] = q[i] + (dq_old[i] + dq_new[i]) * c1


@njit(parallel=True, cache=True)
def _step_criteria(h, csig, mu_max, rho, u, S, cbrt, drho, du, dS, dcbrt, courant, alpha, beta,
                   k, floors, enabled, skip_small, out):
    """Per-particle dt of each criterion into out (5, N); inf where a criterion is inactive.

    ``skip_small``: a quantity below twice its floor does not limit the step of its particle
    (OpenSPH's derivative criterion); otherwise the floor only softens the ratio.
    """
    inf = np.inf
    for i in prange(h.shape[0]):
        c = csig[i]
        sig = c + 1.2 * (alpha * c + beta * mu_max[i])
        out[0, i] = courant * h[i] / sig if sig > 0.0 else inf
        out[1, i] = inf
        out[2, i] = inf
        out[3, i] = inf
        out[4, i] = inf
        if enabled[1]:
            d = abs(drho[i])
            q = abs(rho[i])
            if d > 0.0 and not (skip_small and q < 2.0 * floors[1]):
                out[1, i] = k * (q + floors[1]) / d
        if enabled[2]:
            d = abs(du[i])
            q = abs(u[i])
            if d > 0.0 and not (skip_small and q < 2.0 * floors[2]):
                out[2, i] = k * (q + floors[2]) / d
        if enabled[3]:
            ss = (S[i, 0] ** 2 + S[i, 1] ** 2 + S[i, 2] ** 2
                  + 2.0 * (S[i, 3] ** 2 + S[i, 4] ** 2 + S[i, 5] ** 2))
            ds = (dS[i, 0] ** 2 + dS[i, 1] ** 2 + dS[i, 2] ** 2
                  + 2.0 * (dS[i, 3] ** 2 + dS[i, 4] ** 2 + dS[i, 5] ** 2))
            q = math.sqrt(1.5 * ss)
            if ds > 0.0 and not (skip_small and q < 2.0 * floors[3]):
                out[3, i] = k * (q + floors[3]) / math.sqrt(1.5 * ds)
        if enabled[4]:
            d = abs(dcbrt[i])
            q = cbrt[i]
            if d > 0.0 and not (skip_small and q < 2.0 * floors[4]):
                out[4, i] = k * (q + floors[4]) / d


@njit(parallel=True, cache=True)
def _list_valid(x, h, x0, h0, skin):
    """True while every particle moved less than skin h0 minus its growth of h."""
    bad = 0
    for i in prange(x.shape[0]):
        d = math.sqrt((x[i, 0] - x0[i, 0]) ** 2 + (x[i, 1] - x0[i, 1]) ** 2
                      + (x[i, 2] - x0[i, 2]) ** 2)
        grow = h[i] - h0[i]
        if grow > 0.0:
            d += grow
        if not d <= skin * h0[i]:
            bad += 1
    return bad == 0


@njit(cache=True)
def _first_bad(x, v, rho, u, h, S, cbrt):
    """(quantity code, particle) of the first non-finite / non-physical value, or (-1, -1)."""
    n = x.shape[0]
    for i in range(n):
        for c in range(3):
            if not math.isfinite(x[i, c]):
                return 0, i
            if not math.isfinite(v[i, c]):
                return 1, i
        if not (rho[i] > 0.0 and math.isfinite(rho[i])):
            return 2, i
        if not math.isfinite(u[i]):
            return 3, i
        if not (h[i] > 0.0 and math.isfinite(h[i])):
            return 4, i
        for c in range(6):
            if not math.isfinite(S[i, c]):
                return 5, i
        if not math.isfinite(cbrt[i]):
            return 6, i
    return -1, -1


@njit(cache=True)
def _first_bad_rate(acc, drho, du, dh, dS, dcbrt):
    """(quantity code, particle) of the first non-finite derivative, or (-1, -1)."""
    for i in range(acc.shape[0]):
        for c in range(3):
            if not math.isfinite(acc[i, c]):
                return 0, i
        if not math.isfinite(drho[i]):
            return 1, i
        if not math.isfinite(du[i]):
            return 2, i
        if not math.isfinite(dh[i]):
            return 3, i
        for c in range(6):
            if not math.isfinite(dS[i, c]):
                return 4, i
        if not math.isfinite(dcbrt[i]):
            return 5, i
    return -1, -1


@njit(parallel=True, cache=True)
def _conserved(x, v, m, u):
    """(mass, p[3], L[3], E_kin, E_int) as a length-9 array."""
    n = x.shape[0]
    M = 0.0
    px = 0.0
    py = 0.0
    pz = 0.0
    lx = 0.0
    ly = 0.0
    lz = 0.0
    ek = 0.0
    ei = 0.0
    for i in prange(n):
        mi = m[i]
        M += mi
        px += mi * v[i, 0]
        py += mi * v[i, 1]
        pz += mi * v[i, 2]
        lx += mi * (x[i, 1] * v[i, 2] - x[i, 2] * v[i, 1])
        ly += mi * (x[i, 2] * v[i, 0] - x[i, 0] * v[i, 2])
        lz += mi * (x[i, 0] * v[i, 1] - x[i, 1] * v[i, 0])
        ek += 0.5 * mi * (v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2)
        ei += mi * u[i]
    out = np.empty(9)
    out[0] = M
    out[1] = px
    out[2] = py
    out[3] = pz
    out[4] = lx
    out[5] = ly
    out[6] = lz
    out[7] = ek
    out[8] = ei
    return out


# ---------------------------------------------------------------- the solver
_STATE = ("x", "v", "rho", "u", "h", "S", "cbrt")
_DERIV = ("acc", "drho", "du", "dh", "dS", "dcbrt")
_DERIV_OF = {"x": "acc", "rho": "drho", "u": "du", "h": "dh", "S": "dS", "cbrt": "dcbrt"}


#: particle count below which :meth:`Solver.step` uses one numba thread. Measured on the 2-core
#: machine under load (docs/performance.md): one thread took 0.59x, 0.78x and 0.59x the step
#: time of two at 638, 2282 and 5500 particles.
SERIAL_BELOW = 2_000


class Solver:
    """Predictor-corrector SPH solver for a set of particles (module docstring).

    ``state``: the initial :class:`~sph.fragmentation.state.ParticleState` (D and body ids used
    as given). ``flaws``: a :class:`sph.fragmentation.damage.Flaws` for the particles in state
    order (required when ``physics.fracture``). ``accelerations``: the gravity seam.
    """

    def __init__(self, state: ParticleState, material: Material, physics: Physics | None = None,
                 numerics: Numerics | None = None, *, flaws=None, accelerations=()):
        self.material = material
        self.physics = physics if physics is not None else Physics()
        self.numerics = numerics if numerics is not None else Numerics()
        self.accelerations = list(accelerations)
        self.mat = material.as_array()
        n = state.n
        if n < 1:
            raise ValueError("state must hold at least one particle")
        if self.physics.fracture:
            if flaws is None:
                raise ValueError("physics.fracture needs flaws (sph.fragmentation.damage.sample_flaws)")
            if flaws.n_particles != n:
                raise ValueError(f"flaws are for {flaws.n_particles} particles, state has {n}")
            self.flaw_offsets = np.ascontiguousarray(flaws.offsets, dtype=np.int64)
            self.flaw_thresholds = np.ascontiguousarray(flaws.thresholds, dtype=np.float64)
        else:
            self.flaw_offsets = np.zeros(n + 1, dtype=np.int64)
            self.flaw_thresholds = np.zeros(0, dtype=np.float64)
        # a state that is already damaged keeps its damage under the activated-fraction cap
        counts = np.diff(self.flaw_offsets)
        self.n_act_max = np.ceil(np.clip(state.damage, 0.0, 1.0) * counts).astype(np.int64)
        self.t = float(state.t)
        self.n = n
        # particle arrays in the solver's (spatially sorted) order
        a = {
            "x": state.x.copy(), "v": state.v.copy(), "m": state.m.copy(),
            "rho": state.rho.copy(), "u": state.u.copy(), "h": state.h.copy(),
            "S": state.S.copy() if self.physics.strength else np.zeros((n, 6)),
            "cbrt": np.cbrt(np.clip(state.damage, 0.0, 1.0)),
            "body": state.body.copy(), "pid": np.arange(n, dtype=np.int64),
            "acc": np.zeros((n, 3)), "drho": np.zeros(n), "du": np.zeros(n), "dh": np.zeros(n),
            "dS": np.zeros((n, 6)), "dcbrt": np.zeros(n),
        }
        self._a = a
        self._allocate()
        self.step_count = 0
        self._history: dict[str, list] = {k: [] for k in
                                          ("t", "dt", "criterion", "particle", "neighbours",
                                           "mass", "momentum", "angular_momentum",
                                           "kinetic_energy", "internal_energy",
                                           "potential_energy")}
        self._stage_limits(a)
        self._evaluate(a)          # derivatives at the initial state -> d_n
        for k in _DERIV:
            a[k][...] = self._d[k]
        self._next = self._choose_dt()
        self.energy0 = self.total_energy()
        self._record(0.0, ("courant", -1), self._energies(a))

    def _allocate(self):
        """Scratch buffers and constants derived from the configuration."""
        a = self._a
        n = self.n
        self._p = {k: np.empty_like(a[k]) for k in _STATE}            # predicted state
        self._d = {k: np.empty_like(a[k]) for k in _DERIV}            # new derivatives
        self._P = np.zeros(n)
        self._cs = np.zeros(n)
        self._sigma = np.zeros((n, 6))
        self._R = np.zeros((n, 6))  # artificial stress (Numerics.artificial_stress)
        self._csig = np.zeros(n)
        self._mu_max = np.zeros(n)
        self._active = np.ones(n, dtype=np.uint8)
        self._dt_work = np.empty((5, n))
        self._search = NeighbourSearch()
        self._damage_mode = eq.damage_mode(self.numerics)
        self._eos = eq.EOS_IDEAL_GAS if self.physics.eos == "ideal_gas" else eq.EOS_TILLOTSON
        self._floors = np.array([0.0, self.numerics.density_floor, self.numerics.energy_floor,
                                 self.numerics.stress_floor, self.numerics.damage_floor])
        enabled = [c in self.numerics.criteria for c in CRITERION_NAMES[:5]]
        enabled[3] = enabled[3] and self.physics.strength
        enabled[4] = enabled[4] and self.physics.fracture
        self._enabled = np.array(enabled, dtype=np.bool_)
        self.last_neighbours = 0.0
        self.pair_count = 0
        self.rebuilds = 0
        self._nb = None

    # ------------------------------------------------------------ checkpoints
    def checkpoint_data(self) -> dict:
        """Everything needed to continue this run exactly (see :meth:`restore`)."""
        data = {f"array_{k}": v for k, v in self._a.items()}
        data.update(flaw_offsets=self.flaw_offsets, flaw_thresholds=self.flaw_thresholds,
                    n_act_max=self.n_act_max, t=self.t, step_count=self.step_count,
                    energy0=self.energy0, next_dt=self._next[0], next_criterion=self._next[1],
                    next_particle=self._next[2], neighbour_x0=self._nb_x0,
                    neighbour_h0=self._nb_h0)
        data["history"] = self.history
        return data

    @property
    def _yield_criterion(self) -> int:
        """The numba code of ``physics.yield_criterion`` (sph.fragmentation.equations.YIELD_*)."""
        if self.physics.yield_criterion == "drucker_prager":
            return eq.YIELD_DRUCKER_PRAGER
        return eq.YIELD_VON_MISES

    @classmethod
    def restore(cls, data: dict, material: Material, physics: Physics, numerics: Numerics,
                accelerations=()) -> "Solver":
        """A solver continuing from :meth:`checkpoint_data` (bit-for-bit the same run)."""
        self = cls.__new__(cls)
        self.material = material
        self.physics = physics
        self.numerics = numerics
        self.accelerations = list(accelerations)
        self.mat = material.as_array()
        self._a = {k[len("array_"):]: np.ascontiguousarray(v) for k, v in data.items()
                   if k.startswith("array_")}
        self.n = int(self._a["x"].shape[0])
        self.flaw_offsets = np.ascontiguousarray(data["flaw_offsets"], dtype=np.int64)
        self.flaw_thresholds = np.ascontiguousarray(data["flaw_thresholds"], dtype=np.float64)
        self.n_act_max = np.ascontiguousarray(data["n_act_max"], dtype=np.int64)
        self.t = float(data["t"])
        self.step_count = int(data["step_count"])
        self.energy0 = float(data["energy0"])
        crit = data["next_criterion"]
        self._next = (float(data["next_dt"]), crit.decode() if isinstance(crit, bytes) else str(crit),
                      int(data["next_particle"]))
        self._allocate()
        # the same neighbour list as the interrupted run (same build positions, same order)
        self._build(np.ascontiguousarray(data["neighbour_x0"]),
                    np.ascontiguousarray(data["neighbour_h0"]))
        hist = data["history"]
        self._history = {k: list(np.asarray(v)) for k, v in hist.items()}
        return self

    # ------------------------------------------------------------ internals
    def _ensure_neighbours(self, s):
        """A neighbour list valid for state ``s`` (a Verlet list with a skin).

        The list is built with h inflated by (1 + skin), so it holds every pair with
        r < (1 + skin)(h_i + h_j); it stays valid while every particle has moved by
        less than skin h_i0 minus its growth of h since the build (then no pair can
        have entered the support unseen); pairs beyond the support contribute an
        exact zero. At each rebuild the particle arrays are sorted spatially.
        """
        skin = self.numerics.neighbour_skin
        if (self._nb is not None and skin > 0.0
                and _list_valid(s["x"], s["h"], self._nb_x0, self._nb_h0, skin)):
            return
        hs = s["h"] * (1.0 + skin)
        order, keys, grid = spatial_order(s["x"], hs, self.numerics.cell_factor)
        if np.any(order[1:] < order[:-1]):  # permute everything to the cell order
            a = self._a
            for k, arr in a.items():
                a[k] = np.ascontiguousarray(arr[order])
            if s is not a:
                for k in _STATE:
                    s[k] = np.ascontiguousarray(s[k][order])
            hs = hs[order]
            order = np.arange(self.n, dtype=order.dtype)
        self._build(s["x"], s["h"], hs, order, keys, grid)

    def _build(self, x, h, hs=None, order=None, keys=None, grid=None):
        if hs is None:
            hs = h * (1.0 + self.numerics.neighbour_skin)
            order, keys, grid = spatial_order(x, hs, self.numerics.cell_factor)
        self._nb = self._search.find(x, hs, order, keys, grid)
        self._nb_x0 = x.copy()
        self._nb_h0 = h.copy()
        self.rebuilds += 1

    def _stage_limits(self, s):
        """Plastic return of S and the damage cap, applied after every update of a state."""
        if self.physics.strength:
            eq.apply_yield(s["S"], s["rho"], s["u"], s["cbrt"], self.mat,
                           self.physics.yield_softening, self.physics.radial_return,
                           self.physics.damaged_yield, self._yield_criterion)
        if self.physics.fracture:
            mode, floor, _, _ = self._damage_mode
            eq.limit_damage(s["cbrt"], self._a["pid"], self.flaw_offsets, self.n_act_max, mode,
                            floor)

    def _evaluate(self, s):
        """Derivatives at state ``s`` (dict of arrays) into self._d; neighbour search included."""
        a = self._a
        d = self._d
        num = self.numerics
        ph = self.physics
        self._ensure_neighbours(s)
        x, v, rho, u, h, S, cbrt = (s[k] for k in _STATE)
        offsets, index = self._nb
        self.pair_count = int(offsets[-1])
        self.last_neighbours = self.pair_count / self.n
        eq.particle_stress(rho, u, S, cbrt, self.mat, self._eos, ph.gamma, ph.strength,
                           ph.damaged_yield, self._P, self._cs, self._sigma, self._csig)
        restrict = ph.strength and num.sum_only_undamaged
        if restrict:
            eq.shear_active(cbrt, u, self._P, self.mat, ph.yield_softening, self._yield_criterion,
                            self._active)
        eq.pair_loop(x, v, a["m"], rho, h, self._cs, u, self._P, S, self._sigma, offsets, index,
                     self.mat, ph.strength, num.rotation_terms, num.strain_rate_correction,
                     num.av_alpha, num.av_beta, num.av_epsilon, num.av_conductivity,
                     a["body"], self._active, restrict, num.corrected_stress_work,
                     d["drho"], d["dh"], d["du"], d["dS"], d["acc"], self._mu_max)
        if num.artificial_stress > 0.0:
            artificial_stress.stress_tensor(self._sigma, rho, num.artificial_stress, self._R)
            artificial_stress.add_forces(x, v, a["m"], rho, h, self._R, offsets, index, d["acc"], d["du"])
        for g in self.accelerations:
            g.add_acceleration(x, a["m"], h, d["acc"])
        if ph.fracture:
            mode, floor, cg, radius = self._damage_mode
            eq.damage_derivative(self._sigma, cbrt, a["m"], rho, h, self._cs, a["pid"],
                                 self.flaw_offsets, self.flaw_thresholds, self.n_act_max,
                                 self.mat, mode, floor, cg, radius, d["dcbrt"])
        else:
            d["dcbrt"][:] = 0.0

    def _choose_dt(self):
        """(dt, criterion name, particle original index) for the next step."""
        a = self._a
        num = self.numerics
        _step_criteria(a["h"], self._csig, self._mu_max, a["rho"], a["u"], a["S"], a["cbrt"],
                       a["drho"], a["du"], a["dS"], a["dcbrt"], num.courant, num.av_alpha,
                       num.av_beta, num.derivative_factor, self._floors, self._enabled,
                       num.skip_small_values, self._dt_work)
        w = self._dt_work
        idx = np.argmin(w, axis=1)
        vals = w[np.arange(5), idx]
        c = int(np.argmin(vals))
        dt = float(vals[c])
        if not dt < num.dt_max:
            return num.dt_max, "dt_max", -1
        return dt, CRITERION_NAMES[c], int(a["pid"][idx[c]])

    def _energies(self, s):
        """(conserved sums of :func:`_conserved`, potential energy) of state ``s``."""
        m = self._a["m"]
        return (_conserved(s["x"], s["v"], m, s["u"]),
                sum(g.potential_energy(s["x"], m, s["h"]) for g in self.accelerations))

    def _record(self, dt, limit, energies):
        cons, pot = energies
        H = self._history
        H["t"].append(self.t)
        H["dt"].append(dt)
        H["criterion"].append(CRITERION_NAMES.index(limit[0]))
        H["particle"].append(limit[1])
        H["neighbours"].append(self.last_neighbours)
        H["mass"].append(cons[0])
        H["momentum"].append(cons[1:4].copy())
        H["angular_momentum"].append(cons[4:7].copy())
        H["kinetic_energy"].append(cons[7])
        H["internal_energy"].append(cons[8])
        H["potential_energy"].append(pot)

    def _fail(self, quantity, particle, limit, dt, reason="non-finite or non-physical"):
        """Raise :class:`SimulationError`; ``particle``: index in the solver's order (-1: none)."""
        crit, cp = limit
        pid = int(self._a["pid"][particle]) if particle >= 0 else -1
        body = int(self._a["body"][particle]) if particle >= 0 else -1
        msg = (f"run stopped at t = {self.t:.6g} s (step {self.step_count + 1}, dt = {dt:.3g} s "
               f"limited by '{crit}' at particle {cp}): {reason} {quantity}"
               + (f" in particle {pid} (body {body})" if pid >= 0 else ""))
        raise SimulationError(msg, t=self.t, particle=pid, quantity=quantity, criterion=crit)

    # ------------------------------------------------------------ public
    def first_bad(self) -> tuple[str, int] | None:
        """(quantity, particle original index) of the first non-finite or non-physical value of
        the current state, or None when it is good."""
        a = self._a
        code, i = _first_bad(a["x"], a["v"], a["rho"], a["u"], a["h"], a["S"], a["cbrt"])
        return None if code < 0 else (_QUANTITIES[code], int(a["pid"][i]))

    @property
    def next_dt(self) -> float:
        """The step size the criteria allow now."""
        return self._next[0]

    def step(self, dt_limit: float | None = None) -> StepInfo:
        """Advance by one step (no longer than ``dt_limit``); returns what limited it.

        Below ``SERIAL_BELOW`` particles the step runs its kernels on one numba thread: there the
        wake-up of the worker threads costs more than the work it shares."""
        if self.n >= SERIAL_BELOW or numba.get_num_threads() == 1:
            return self._step(dt_limit)
        before = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            return self._step(dt_limit)
        finally:
            numba.set_num_threads(before)

    def _step(self, dt_limit):
        num = self.numerics
        dt, crit, part = self._next
        if dt_limit is not None and dt_limit < dt * (1.0 + 1e-6):
            dt, crit, part = dt_limit, "output", -1
        a, p, d = self._a, self._p, self._d
        code, i = _first_bad(a["x"], a["v"], a["rho"], a["u"], a["h"], a["S"], a["cbrt"])
        if code >= 0:                      # changed since the last step (e.g. by a hook)
            self._fail(_QUANTITIES[code], i, (crit, part), dt,
                       reason="the state before the step holds a non-finite or non-physical")
        if dt < num.dt_min and crit != "output":
            i = int(np.flatnonzero(a["pid"] == part)[0]) if part >= 0 else -1
            self._fail(f"time step ({crit} criterion)", i, (crit, part), dt,
                       reason=f"step {dt:.3g} s below dt_min = {num.dt_min:g} s (runaway):")
        _predict_x(dt, a["x"], a["v"], a["acc"], p["x"], p["v"])
        for k in ("rho", "u", "h", "cbrt"):
            _predict_q(dt, a[k], a[_DERIV_OF[k]], p[k])
        _predict_q(dt, a["S"].reshape(-1), a["dS"].reshape(-1), p["S"].reshape(-1))
        self._stage_limits(p)
        self._evaluate(p)
        code, i = _first_bad_rate(d["acc"], d["drho"], d["du"], d["dh"], d["dS"], d["dcbrt"])
        if code >= 0:
            self._fail(_RATES[code], i, (crit, part), dt)
        _correct_x(dt, p["x"], p["v"], a["acc"], d["acc"])
        for k in ("rho", "u", "h"):
            _correct_q(dt, p[k], a[_DERIV_OF[k]], d[_DERIV_OF[k]])
        _correct_from(dt, a["cbrt"], p["cbrt"], a["dcbrt"], d["dcbrt"])
        _correct_q(dt, p["S"].reshape(-1), a["dS"].reshape(-1), d["dS"].reshape(-1))
        self._stage_limits(p)
        code, i = _first_bad(p["x"], p["v"], p["rho"], p["u"], p["h"], p["S"], p["cbrt"])
        if code >= 0:
            self._fail(_QUANTITIES[code], i, (crit, part), dt)
        energies = self._energies(p)
        E = energies[0][7] + energies[0][8] + energies[1]
        ref = abs(self.energy0) if self.energy0 != 0.0 else 1.0
        if abs(E - self.energy0) > num.energy_limit * ref:
            # nothing accepted: state(), the derivatives and the history stay those of the last good step
            dE = a["m"] * (0.5 * ((p["v"] ** 2).sum(axis=1) - (a["v"] ** 2).sum(axis=1)) + p["u"] - a["u"])
            i = int(np.argmax(np.abs(dE)))
            self._fail("total energy", i, (crit, part), dt,
                       reason=f"relative energy error {(E - self.energy0) / ref:.3g} exceeds energy_limit = "
                              f"{num.energy_limit:g}; the largest change ({dE[i]:.3g} J) is the")
        # accept: swap state and predicted buffers, new derivatives become current
        for k in _STATE:
            a[k], p[k] = p[k], a[k]
        for k in _DERIV:
            a[k], d[k] = d[k], a[k]
        self.t += dt
        self.step_count += 1
        # the stress-state fields (P, cs, sigma) are those of the predicted state
        self._next = self._choose_dt()
        self._record(dt, (crit, part), energies)
        return StepInfo(self.step_count, self.t, dt, crit, part, self.last_neighbours)

    def run(self, t_end: float, callback=None, stop_times=()):
        """Step until ``t_end`` [s], landing exactly on each of ``stop_times``.

        ``callback(solver, info)`` is called after every step; returning True stops.
        """
        targets = sorted(t for t in stop_times if t > self.t) + [t_end]
        for target in targets:
            while self.t < target * (1.0 - 1e-12) - 1e-300:
                remaining = target - self.t
                info = self.step(remaining)
                if info.criterion == "output":
                    self.t = target
                if callback is not None and callback(self, info):
                    return

    def total_energy(self) -> float:
        a = self._a
        cons = _conserved(a["x"], a["v"], a["m"], a["u"])
        pot = sum(g.potential_energy(a["x"], a["m"], a["h"]) for g in self.accelerations)
        return float(cons[7] + cons[8] + pot)

    def state(self) -> ParticleState:
        """The current state in the original particle order, P and cs evaluated at it."""
        a = self._a
        P = np.empty(self.n)
        cs = np.empty(self.n)
        sigma = np.empty((self.n, 6))
        csig = np.empty(self.n)
        eq.particle_stress(a["rho"], a["u"], a["S"], a["cbrt"], self.mat, self._eos,
                           self.physics.gamma, self.physics.strength, self.physics.damaged_yield,
                           P, cs, sigma, csig)
        inv = np.empty(self.n, dtype=np.int64)
        inv[a["pid"]] = np.arange(self.n)
        return ParticleState(x=a["x"][inv], v=a["v"][inv], m=a["m"][inv], rho=a["rho"][inv],
                             u=a["u"][inv], h=a["h"][inv], p=P[inv], cs=cs[inv], S=a["S"][inv],
                             damage=a["cbrt"][inv] ** 3, body=a["body"][inv], t=self.t)

    def derivatives(self) -> dict[str, np.ndarray]:
        """The current derivatives (acc, drho, du, dh, dS, dcbrt) in the original order."""
        a = self._a
        inv = np.empty(self.n, dtype=np.int64)
        inv[a["pid"]] = np.arange(self.n)
        return {k: a[k][inv].copy() for k in _DERIV}

    @property
    def history(self) -> dict[str, np.ndarray]:
        """Per-step diagnostics as arrays (criterion as codes into CRITERION_NAMES)."""
        return {k: np.array(v) for k, v in self._history.items()}
