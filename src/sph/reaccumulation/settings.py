"""The numerics of the reaccumulation (Section 2.3 of Sevecek et al. 2017): ``ReaccumulationSettings``.

The paper's defaults: leapfrog with dt = 5 s for 50,000 steps, tree gravity (Eq. 13) with
opening angle 0.5 rad, perfect merging. The settings' "(module docstring)" references point
to the modules that implement them: :mod:`~sph.reaccumulation.collisions` (the collision
models), :mod:`~sph.reaccumulation.exemptions` (the contact rule's exempt pairs),
:mod:`~sph.reaccumulation.escape` (escapers and ballistic bodies) and
:mod:`~sph.reaccumulation.nbody` (the run, its shortcuts and checkpoints).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from fits.units import in_range, positive
from sph.handoff.bodies import G_SI
from sph.handoff.contacts import CONTACT_RULES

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
