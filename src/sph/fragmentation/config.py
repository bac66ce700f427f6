r"""Configuration of the fragmentation phase: typed, frozen, validated dataclasses.

``FragmentationConfig`` = ``Scene`` (what hits what) + ``Material`` (Table 1) +
``Physics`` (which terms are in the equations) + ``Numerics`` (how they are
solved) + run control (t_handoff, output times, seed, checkpoints). Every value is
checked when the object is made, so bad input fails with a ValueError naming the
parameter and its allowed range before any work starts. Lengths, speeds, times
and angles accept astropy Quantities (converted to m, m/s, s, deg).

TOML: :meth:`FragmentationConfig.to_toml` writes the complete effective
configuration (tables ``[scene]``, ``[material]``, ``[physics]``, ``[numerics]``,
``[run]``) and :meth:`FragmentationConfig.from_toml` reads it back; a file may give
only the values that differ from the defaults. Every output file stores this TOML.

Defaults follow the paper (Table 1, Section 3): basalt, D_pb = 10 km, 5 km/s,
45 deg, 1e5 target particles, C = 1, alpha_AV = 1.5, beta_AV = 3, t_handoff = 10 s. The
rheology of damaged material follows OpenSPH (damaged yield stress, stress sums over undamaged
pairs of one body, damage radius 2h), whose state reaccumulates into the paper's fragments;
docs/fragments.md gives the evidence and the previous values.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from breakups.settings import Settings, check_choice, check_keys, choice, flag, integer, number, numbers, table, text

from sph.fragmentation.damage import damage_radius_factor
from sph.fragmentation.materials import Material, basalt

EOS_CHOICES = ("tillotson", "ideal_gas")
YIELD_CRITERIA = ("von_mises", "drucker_prager")
RATE_LAWS = ("cbrt_n", "independent", "linear_n")
CRACK_SPEEDS = ("longitudinal", "longitudinal_local", "eos")
LATTICES = ("random", "aligned")
PLACEMENTS = ("line_of_centres", "impact_parameter")
CRITERIA = ("courant", "density", "energy", "stress", "damage")
#: Fewest impactor particles a run accepts (scene.n_impactor, scene.impactor_min_particles): one
#: particle gives the target 25 % more momentum than 13 to 1000 do (docs/performance.md, "sph: a
#: tiny projectile resolved by few particles").
IMPACTOR_PARTICLE_FLOOR = 10
#: The paper's fewest impactor particles (Section 3): a run with fewer warns.
PAPER_IMPACTOR_PARTICLES = 100


@dataclass(frozen=True)
class Scene(Settings):
    """The impact: target D_pb, projectile, speed, angle and resolution.

    The projectile is given by exactly one of ``d_proj`` [m], ``q_ratio`` (Q/Q*_D,
    Eq. 14) or ``q_eff_ratio`` (Q_eff/Q*_D, Eqs. 18-20), the ratios with Q*_D of
    ``qd_star_law`` at D_pb (via :func:`fits.projectile_diameter`). ``phi`` [deg] is
    the impact angle from the surface normal, in [0, 90). ``n_impactor`` None gives
    the paper's resolution max(``impactor_min_particles``, N_target (d/D_pb)^3); both are at least
    :data:`IMPACTOR_PARTICLE_FLOOR`, and a projectile of fewer than
    :data:`PAPER_IMPACTOR_PARTICLES` particles makes the run warn (:func:`sph.fragmentation.runner.prepare`).
    ``lattice``: "random" (default) turns the target's and the impactor's HCP lattices by
    rotations drawn from the run's seed; "aligned" keeps them on the axes
    (:func:`sph.fragmentation.initial.lattice_rotations` says why). ``placement``: where the impactor starts
    (:func:`sph.fragmentation.initial.impact_scene`): "line_of_centres" (default) at the contact distance
    along the line at phi, which adds about half a target lattice spacing times sin phi to the
    impact parameter; "impact_parameter" keeps b = (R + r) sin phi of Eqs. (18)-(19), which
    matters at grazing angles.
    """

    TABLE: ClassVar[str] = "scene"

    D_pb: float = number(10e3, "m", low=0.0, low_open=True)
    v_imp: float = number(5e3, "m/s", low=0.0, low_open=True)
    phi: float = number(45.0, "deg", low=0.0, high=90.0, high_open=True)
    d_proj: float | None = number(None, "m", low=0.0, low_open=True, optional=True)
    q_ratio: float | None = number(None, low=0.0, low_open=True, optional=True)
    q_eff_ratio: float | None = number(None, low=0.0, low_open=True, optional=True)
    n_target: int = integer(100_000, low=1)
    n_impactor: int | None = integer(None, low=1, optional=True)
    impactor_min_particles: int = integer(100, low=1)
    qd_star_law: str = text("benz_asphaug_1999")
    lattice: str = choice("random", LATTICES)
    placement: str = choice("line_of_centres", PLACEMENTS)

    def _check(self):
        given = [k for k in ("d_proj", "q_ratio", "q_eff_ratio") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("scene: give exactly one of d_proj [m], q_ratio (Q/Q*_D) or "
                             f"q_eff_ratio (Q_eff/Q*_D); got {given or 'none'}")
        for name in ("n_impactor", "impactor_min_particles"):
            n = getattr(self, name)
            if n is not None and n < IMPACTOR_PARTICLE_FLOOR:
                raise ValueError(f"scene.{name} must be an integer >= {IMPACTOR_PARTICLE_FLOOR} (fewer particles do "
                                 f"not resolve the projectile), got {n}")
        if self.d_proj is not None and self.d_proj > self.D_pb:
            raise ValueError(f"scene.d_proj must be in (0, D_pb = {self.D_pb:g}] m, got {self.d_proj:g}")
        if self.q_ratio is not None or self.q_eff_ratio is not None:
            from fits.energy import QD_LAWS

            check_choice(self.qd_star_law, "scene.qd_star_law", QD_LAWS)

    def projectile_diameter(self, density: float = 2700.0) -> float:
        """d [m]: ``d_proj`` or the diameter giving the requested Q/Q*_D or Q_eff/Q*_D."""
        if self.d_proj is not None:
            return self.d_proj
        from fits import projectile_diameter

        if self.q_ratio is not None:
            d = projectile_diameter(self.D_pb, self.v_imp, self.q_ratio, law=self.qd_star_law,
                                    rho_pb=density)
        else:
            d = projectile_diameter(self.D_pb, self.v_imp, self.q_eff_ratio, phi=self.phi,
                                    effective=True, law=self.qd_star_law, rho_pb=density)
        if not d <= self.D_pb:
            raise ValueError(f"scene: the requested energy ratio needs a projectile of {d:g} m, "
                             f"larger than the target (D_pb = {self.D_pb:g} m)")
        return float(d)


@dataclass(frozen=True)
class Physics(Settings):
    """Which terms enter the equations (Section 2.1).

    ``eos``: "tillotson" (the material's Tillotson EOS) or "ideal_gas" (P = (gamma-1)
    rho u, for hydro tests). ``strength``: evolve the deviatoric stress (Hooke, Eq. 8)
    with von Mises yielding; off = a fluid. ``fracture``: Grady-Kipp damage (needs
    ``strength``). ``yield_softening``: Y = Y0 (1 - u/u_melt) instead of the paper's
    constant Y0. ``radial_return``: f = min(Y/sqrt(3 J2), 1) instead of the paper's
    f = min(Y^2/(3 J2), 1). ``damaged_yield`` (default true): damage lowers the yield stress
    to (1 - D) Y and the stress is sigma = -(1 - D H(-P)) P 1 + S (OpenSPH's von Mises
    rheology); false gives the paper's sigma = -(1 - D H(-P)) P 1 + (1 - D) f S with the
    undamaged Y, whose state does not reaccumulate into fragments (docs/fragments.md).
    ``yield_criterion``: "von_mises" (the paper's, default) or "drucker_prager", the
    pressure-dependent strength of intact and damaged rock of Collins et al. (2004)
    (:func:`sph.fragmentation.rheology.drucker_prager_yield`, with the material's ``cohesion``,
    ``internal_friction`` and ``dry_friction``); it needs ``damaged_yield`` (damage enters
    through Y(P, D)) and always returns radially onto sqrt(J2) = Y.
    """

    TABLE: ClassVar[str] = "physics"

    eos: str = choice("tillotson", EOS_CHOICES)
    gamma: float = number(5.0 / 3.0, low=1.0, low_open=True)
    strength: bool = flag(True)
    fracture: bool = flag(True)
    yield_softening: bool = flag(False)
    radial_return: bool = flag(False)
    damaged_yield: bool = flag(True)
    yield_criterion: str = choice("von_mises", YIELD_CRITERIA)

    def _check(self):
        if self.fracture and not self.strength:
            raise ValueError("physics.fracture needs physics.strength = true "
                             "(damage acts on the stress of a solid)")
        if self.yield_criterion == "drucker_prager" and not self.damaged_yield:
            raise ValueError("physics.yield_criterion = 'drucker_prager' needs "
                             "physics.damaged_yield = true (damage enters through Y(P, D))")
        if self.strength and self.eos != "tillotson":
            raise ValueError("physics.strength needs physics.eos = 'tillotson' "
                             "(an ideal gas has no shear modulus)")


@dataclass(frozen=True)
class Numerics(Settings):
    r"""How the equations are solved.

    Time step (see :mod:`sph.fragmentation.integrator`): dt = min over the enabled ``criteria`` of

    * Courant: ``courant`` * h_i / (c_i + 1.2 (alpha_AV c_i + beta_AV max_j |mu_ij|)),
      c_i the longitudinal signal speed (EOS sound speed with the shear term
      4 mu (1 - D) / (3 rho) when the body has strength). C = 1 (Table 1) means that
      this signal crosses one smoothing length h (half the kernel support, about
      1.1 lattice spacings at eta = 1.2) per step.
    * derivatives: ``derivative_factor`` * (|q_i| + floor_q) / |dq_i/dt| for q = rho,
      u, S (von Mises norm sqrt(3/2 S:S)) and D^(1/3), with the floors
      ``density_floor`` [kg/m^3], ``energy_floor`` [J/kg], ``stress_floor`` [Pa] and
      ``damage_floor`` [1]: a quantity that is negligible in a few particles does not
      set the step for all. With ``skip_small_values`` a quantity below twice its floor
      does not limit its particle's step at all (OpenSPH's rule), so that stresses held
      near zero by yielding (molten material) do not stall the run.

    limited to [``dt_min``, ``dt_max``]; a step that would need less than dt_min stops
    the run (a runaway), as does a relative error of the total energy above
    ``energy_limit``.

    ``eta``: h = eta (m/rho)^(1/3) at the start (1.2: about 56 neighbours inside an HCP
    lattice, the paper's ~50). ``av_alpha``, ``av_beta``, ``av_epsilon``: Eqs. (10)-(11).
    ``av_conductivity``: alpha_u of Price's (2008) artificial conductivity (0 = off, as in
    the paper; for hydro tests with point explosions, see the Sedov test).
    ``rotation_terms``: the Jaumann terms of the objective stress rate (not in the paper's
    Eq. 4; see :func:`sph.fragmentation.rheology.deviatoric_stress_rate`). ``strain_rate_correction``:
    the strain rate and rotation of Eq. (9) multiplied by the inverse of the kernel
    moment matrix sum_j V_j (r_j - r_i) (x) grad W_ij (Bonet & Lok 1999; makes them exact
    for linear velocity fields, also at free surfaces). Damage: ``damage_rate_law``
    ("cbrt_n": n_a^(1/3) c_g/R_s, "independent", "linear_n"), ``damage_cap_activated``
    (D <= n_a/n_flaws), ``crack_speed`` (which sound speed c_g = 0.4 c uses),
    ``damage_radius`` (R_s: "2h" (default, OpenSPH), the particle's "volume" radius, "h", or
    any multiple "<f>h" of h, f in (0, 100]; :func:`damage_radius_factor`), ``damage_limit``
    (None, or the Appendix C floor on 1 - D, e.g. 1e-12). ``cell_factor``: neighbour
    cell side in units of the median h. ``neighbour_skin``: the neighbour list holds
    pairs within (1 + skin)(h_i + h_j) and is rebuilt only when a particle has moved
    (or its h grown) by skin h (0 = a new search at every evaluation).
    ``sum_only_undamaged``: the deviatoric stress couples only pairs of the same body whose
    particles both still carry shear stress (D < 1, not molten); pressure and viscosity act
    between all pairs (OpenSPH's SUM_ONLY_UNDAMAGED; :func:`sph.fragmentation.equations.pair_loop`).
    ``artificial_stress``: epsilon of Monaghan's (2000) artificial stress against the tensile
    instability (0 = off, as in the paper; Gray et al. 2001 use 0.3; :mod:`sph.fragmentation.artificial_stress`).
    """

    TABLE: ClassVar[str] = "numerics"

    courant: float = number(1.0, low=1e-6, high=10.0)
    derivative_factor: float = number(0.2, low=0.0, low_open=True)
    criteria: tuple = CRITERIA
    density_floor: float = number(0.0, "kg/m3", low=0.0)
    energy_floor: float = number(1e4, "J/kg", low=0.0)
    stress_floor: float = number(1e7, "Pa", low=0.0)
    damage_floor: float = number(0.1, low=0.0)
    dt_min: float = number(1e-9, "s", low=0.0, low_open=True)
    dt_max: float = number(0.1, "s", low=0.0, low_open=True)
    energy_limit: float = number(0.5, low=0.0, low_open=True)
    eta: float = number(1.2, low=0.5, high=3.0)
    av_alpha: float = number(1.5, low=0.0, high=100.0)
    av_beta: float = number(3.0, low=0.0, high=100.0)
    av_epsilon: float = number(0.01, low=1e-6, high=1.0)
    av_conductivity: float = number(0.0, low=0.0, high=10.0)
    rotation_terms: bool = flag(True)
    strain_rate_correction: bool = flag(True)
    damage_rate_law: str = choice("cbrt_n", RATE_LAWS)
    damage_cap_activated: bool = flag(True)
    crack_speed: str = choice("longitudinal", CRACK_SPEEDS)
    damage_radius: str = text("2h")
    damage_limit: float | None = number(None, low=1e-300, high=0.5, optional=True)
    cell_factor: float = number(1.0, low=0.25, high=8.0)
    neighbour_skin: float = number(0.1, low=0.0, high=1.0)
    sum_only_undamaged: bool = flag(True)
    skip_small_values: bool = flag(True)
    corrected_stress_work: bool = flag(False)
    artificial_stress: float = number(0.0, low=0.0, high=1.0)

    def _check(self):
        crit = tuple(self.criteria)
        for c in crit:
            check_choice(c, "numerics.criteria entries", CRITERIA)
        if "courant" not in crit:
            raise ValueError("numerics.criteria must include 'courant' (the stability limit)")
        object.__setattr__(self, "criteria", crit)
        if self.dt_min >= self.dt_max:
            raise ValueError(f"numerics.dt_min must be < dt_max = {self.dt_max:g} s, got {self.dt_min:g}")
        damage_radius_factor(self.damage_radius)


def _material_default() -> Material:
    return basalt()


def _scene_default() -> Scene:
    return Scene(d_proj=1e3)


@dataclass(frozen=True)
class FragmentationConfig(Settings):
    """Everything that defines a fragmentation run (module docstring).

    ``t_handoff`` [s] end time (Table 1: 10 s). ``output_times`` [s]: snapshot times
    in (0, t_handoff] (the final state is always written). ``seed``: the flaw
    distribution's random seed. ``checkpoint_interval`` [s of wall time] between
    checkpoints of a long run.
    """

    scene: Scene = table(Scene, _scene_default)
    material: Material = table(Material, _material_default)
    physics: Physics = table(Physics)
    numerics: Numerics = table(Numerics)
    t_handoff: float = number(10.0, "s", low=0.0, low_open=True)
    output_times: tuple = numbers((), "s")
    seed: int = integer(0, low=0, high=2**63 - 1)
    checkpoint_interval: float = number(300.0, "s", low=0.0, low_open=True)

    HEADER: ClassVar[str] = "asteroid-breakups: fragmentation-phase configuration (SI units, angles in deg)"
    #: The run-control fields, written to the ``[run]`` table.
    RUN: ClassVar[tuple] = ("t_handoff", "output_times", "seed", "checkpoint_interval")

    def _check(self):
        for t in self.output_times:
            if not (0.0 < t <= self.t_handoff):
                raise ValueError(f"output_times must lie in (0, t_handoff = {self.t_handoff:g}] s, got {t:g}")
        if list(self.output_times) != sorted(set(self.output_times)):
            raise ValueError("output_times must be strictly increasing")

    # ------------------------------------------------------------------ TOML
    def to_dict(self) -> dict:
        """Tables ``[scene]``, ``[material]``, ``[physics]``, ``[numerics]`` and ``[run]`` (None dropped)."""
        d = super().to_dict()
        return {**{k: v for k, v in d.items() if k not in self.RUN}, "run": {k: d[k] for k in self.RUN if k in d}}

    @classmethod
    def from_dict(cls, doc: dict) -> "FragmentationConfig":
        """Build from the nested dict of :meth:`to_dict` (missing keys take defaults)."""
        check_keys(doc, {"scene", "material", "physics", "numerics", "run"}, "the configuration")
        run = dict(doc.get("run", {}))
        check_keys(run, set(cls.RUN), "[run]")
        tables = {}
        for name, sub in (("scene", Scene), ("material", Material), ("physics", Physics), ("numerics", Numerics)):
            if name in doc:
                tables[name] = sub.from_dict(doc[name])
        return cls(**tables, **run)


__all__ = ["Scene", "Physics", "Numerics", "FragmentationConfig", "CRITERIA"]
