"""The numerics of the reaccumulation (Section 2.3 of Sevecek et al. 2017): ``ReaccumulationSettings``.

The paper's defaults: leapfrog with dt = 5 s for 50,000 steps, tree gravity (Eq. 13) with
opening angle 0.5 rad, perfect merging. The settings' "(module docstring)" references point
to the modules that implement them: :mod:`~sph.reaccumulation.collisions` (the collision
models), :mod:`~sph.reaccumulation.exemptions` (the contact rule's exempt pairs),
:mod:`~sph.reaccumulation.escape` (escapers and ballistic bodies) and
:mod:`~sph.reaccumulation.nbody` (the run, its shortcuts and checkpoints).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from breakups.settings import Settings, choice, integer, number
from sph.handoff.bodies import G_SI
from sph.handoff.contacts import CONTACT_RULES

COLLISION_MODELS = ("merge", "merge_or_bounce")


@dataclass(frozen=True)
class ReaccumulationSettings(Settings):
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

    TABLE: ClassVar[str] = "reaccumulation"

    dt: float = number(5.0, "s", low=0.0, low_open=True)
    n_steps: int = integer(50_000, low=1)
    opening_angle: float = number(0.5, "rad", low=0.0, high=2.0)
    G: float = number(G_SI, "m3/(kg s2)", low=0.0, low_open=True)
    softening: float = number(0.0, "m", low=0.0)
    cutoff_factor: float = number(20.0, low=0.0, low_open=True)
    cutoff_radius: float | None = number(None, "m", low=0.0, low_open=True, optional=True)
    contact_rule: str = choice("mutual", CONTACT_RULES)
    collision_model: str = choice("merge", COLLISION_MODELS)
    merge_limit: float = number(4.0, low=0.0, low_open=True)
    rotation_limit: float = number(1.0, low=0.0)
    restitution_normal: float = number(0.5, low=0.0, high=1.0)
    restitution_tangent: float = number(1.0, low=0.0, high=1.0)
    ballistic_factor: float = number(30.0, low=1.0, low_open=True, allow_inf=True)
    check_interval: int = integer(10, low=1)
    dt_max: float | None = number(None, "s", low=0.0, low_open=True, optional=True)
    dt_growth_time: float | None = number(None, "s", low=0.0, low_open=True, optional=True)
    quiet_time: float | None = number(None, "s", low=0.0, low_open=True, optional=True)
    seed: int = integer(1, low=0, high=2**32 - 1)
    checkpoint_interval: float = number(300.0, "s", low=0.0, low_open=True)

    def _check(self):
        if self.dt_max is not None and self.dt_max < self.dt:
            raise ValueError(f"reaccumulation.dt_max must be >= dt = {self.dt:g} s, got {self.dt_max:g}")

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

    def physics_key(self) -> dict:
        """The settings that change the result (all but the checkpoint cadence)."""
        d = self.to_dict()
        d.pop("checkpoint_interval")
        return d
