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

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from breakups.inputs import read_text
from fits.units import in_range, positive, to_si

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


def _set(obj, name, value):
    object.__setattr__(obj, name, value)


def _int(value, name, low, high=None):
    if isinstance(value, bool) or not float(value).is_integer():
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    value = int(value)
    if value < low or (high is not None and value > high):
        rng = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{name} must be an integer {rng}, got {value}")
    return value


def _choice(value, name, choices):
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}; got {value!r}")
    return value


@dataclass(frozen=True)
class Scene:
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

    D_pb: float = 10e3
    v_imp: float = 5e3
    phi: float = 45.0
    d_proj: float | None = None
    q_ratio: float | None = None
    q_eff_ratio: float | None = None
    n_target: int = 100_000
    n_impactor: int | None = None
    impactor_min_particles: int = 100
    qd_star_law: str = "benz_asphaug_1999"
    lattice: str = "random"
    placement: str = "line_of_centres"

    def __post_init__(self):
        _set(self, "D_pb", float(positive(self.D_pb, "m", "scene.D_pb")))
        _set(self, "v_imp", float(positive(self.v_imp, "m/s", "scene.v_imp")))
        _set(self, "phi", float(in_range(self.phi, "deg", "scene.phi", 0.0, 90.0,
                                         include_high=False)))
        given = [k for k in ("d_proj", "q_ratio", "q_eff_ratio") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("scene: give exactly one of d_proj [m], q_ratio (Q/Q*_D) or "
                             f"q_eff_ratio (Q_eff/Q*_D); got {given or 'none'}")
        unit = {"d_proj": "m", "q_ratio": "", "q_eff_ratio": ""}[given[0]]
        _set(self, given[0], float(positive(getattr(self, given[0]), unit, f"scene.{given[0]}")))
        if self.d_proj is not None and self.d_proj > self.D_pb:
            raise ValueError(f"scene.d_proj must be in (0, D_pb = {self.D_pb:g}] m, got {self.d_proj:g}")
        _set(self, "n_target", _int(self.n_target, "scene.n_target", 1))
        for name in ("n_impactor", "impactor_min_particles"):
            if getattr(self, name) is not None:
                _set(self, name, _int(getattr(self, name), f"scene.{name}", 1))
                if getattr(self, name) < IMPACTOR_PARTICLE_FLOOR:
                    raise ValueError(f"scene.{name} must be an integer >= {IMPACTOR_PARTICLE_FLOOR} (fewer particles do "
                                     f"not resolve the projectile), got {getattr(self, name)}")
        _choice(self.lattice, "scene.lattice", LATTICES)
        _choice(self.placement, "scene.placement", PLACEMENTS)
        if self.q_ratio is not None or self.q_eff_ratio is not None:
            from fits.energy import QD_LAWS
            if isinstance(self.qd_star_law, str) and self.qd_star_law not in QD_LAWS:
                raise ValueError(f"scene.qd_star_law must be one of {', '.join(QD_LAWS)}; "
                                 f"got {self.qd_star_law!r}")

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
class Physics:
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

    eos: str = "tillotson"
    gamma: float = 5.0 / 3.0
    strength: bool = True
    fracture: bool = True
    yield_softening: bool = False
    radial_return: bool = False
    damaged_yield: bool = True
    yield_criterion: str = "von_mises"

    def __post_init__(self):
        _choice(self.eos, "physics.eos", EOS_CHOICES)
        _choice(self.yield_criterion, "physics.yield_criterion", YIELD_CRITERIA)
        _set(self, "gamma", float(self.gamma))
        if not (math.isfinite(self.gamma) and self.gamma > 1.0):
            raise ValueError(f"physics.gamma must be > 1, got {self.gamma!r}")
        for name in ("strength", "fracture", "yield_softening", "radial_return", "damaged_yield"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"physics.{name} must be true or false, got {getattr(self, name)!r}")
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
class Numerics:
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

    courant: float = 1.0
    derivative_factor: float = 0.2
    criteria: tuple = CRITERIA
    density_floor: float = 0.0
    energy_floor: float = 1e4
    stress_floor: float = 1e7
    damage_floor: float = 0.1
    dt_min: float = 1e-9
    dt_max: float = 0.1
    energy_limit: float = 0.5
    eta: float = 1.2
    av_alpha: float = 1.5
    av_beta: float = 3.0
    av_epsilon: float = 0.01
    av_conductivity: float = 0.0
    rotation_terms: bool = True
    strain_rate_correction: bool = True
    damage_rate_law: str = "cbrt_n"
    damage_cap_activated: bool = True
    crack_speed: str = "longitudinal"
    damage_radius: str = "2h"
    damage_limit: float | None = None
    cell_factor: float = 1.0
    neighbour_skin: float = 0.1
    sum_only_undamaged: bool = True
    skip_small_values: bool = True
    corrected_stress_work: bool = False
    artificial_stress: float = 0.0

    def __post_init__(self):
        _set(self, "courant", float(in_range(self.courant, "", "numerics.courant", 1e-6, 10.0)))
        _set(self, "derivative_factor",
             float(positive(self.derivative_factor, "", "numerics.derivative_factor")))
        crit = tuple(self.criteria)
        for c in crit:
            _choice(c, "numerics.criteria entries", CRITERIA)
        if "courant" not in crit:
            raise ValueError("numerics.criteria must include 'courant' (the stability limit)")
        _set(self, "criteria", crit)
        for name, unit in (("density_floor", "kg/m3"), ("energy_floor", "J/kg"),
                           ("stress_floor", "Pa"), ("damage_floor", "")):
            v = float(to_si(getattr(self, name), unit, f"numerics.{name}"))
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"numerics.{name} must be finite and >= 0 {unit}, got {v!r}")
            _set(self, name, v)
        _set(self, "dt_min", float(positive(self.dt_min, "s", "numerics.dt_min")))
        _set(self, "dt_max", float(positive(self.dt_max, "s", "numerics.dt_max")))
        if self.dt_min >= self.dt_max:
            raise ValueError(f"numerics.dt_min must be < dt_max = {self.dt_max:g} s, got {self.dt_min:g}")
        _set(self, "energy_limit", float(positive(self.energy_limit, "", "numerics.energy_limit")))
        _set(self, "eta", float(in_range(self.eta, "", "numerics.eta", 0.5, 3.0)))
        _set(self, "av_alpha", float(in_range(self.av_alpha, "", "numerics.av_alpha", 0.0, 100.0)))
        _set(self, "av_beta", float(in_range(self.av_beta, "", "numerics.av_beta", 0.0, 100.0)))
        _set(self, "av_epsilon", float(in_range(self.av_epsilon, "", "numerics.av_epsilon", 1e-6, 1.0)))
        _set(self, "av_conductivity", float(in_range(self.av_conductivity, "",
                                                     "numerics.av_conductivity", 0.0, 10.0)))
        for name in ("rotation_terms", "strain_rate_correction", "damage_cap_activated",
                     "sum_only_undamaged", "skip_small_values", "corrected_stress_work"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"numerics.{name} must be true or false, got {getattr(self, name)!r}")
        _choice(self.damage_rate_law, "numerics.damage_rate_law", RATE_LAWS)
        _choice(self.crack_speed, "numerics.crack_speed", CRACK_SPEEDS)
        damage_radius_factor(self.damage_radius)
        if self.damage_limit is not None:
            _set(self, "damage_limit", float(in_range(self.damage_limit, "", "numerics.damage_limit",
                                                      1e-300, 0.5)))
        _set(self, "cell_factor", float(in_range(self.cell_factor, "", "numerics.cell_factor", 0.25, 8.0)))
        _set(self, "neighbour_skin", float(in_range(self.neighbour_skin, "", "numerics.neighbour_skin",
                                                    0.0, 1.0)))
        _set(self, "artificial_stress", float(in_range(self.artificial_stress, "", "numerics.artificial_stress",
                                                       0.0, 1.0)))


def _material_default() -> Material:
    return basalt()


def _scene_default() -> Scene:
    return Scene(d_proj=1e3)


@dataclass(frozen=True)
class FragmentationConfig:
    """Everything that defines a fragmentation run (module docstring).

    ``t_handoff`` [s] end time (Table 1: 10 s). ``output_times`` [s]: snapshot times
    in (0, t_handoff] (the final state is always written). ``seed``: the flaw
    distribution's random seed. ``checkpoint_interval`` [s of wall time] between
    checkpoints of a long run.
    """

    scene: Scene = field(default_factory=_scene_default)
    material: Material = field(default_factory=_material_default)
    physics: Physics = field(default_factory=Physics)
    numerics: Numerics = field(default_factory=Numerics)
    t_handoff: float = 10.0
    output_times: tuple = ()
    seed: int = 0
    checkpoint_interval: float = 300.0

    def __post_init__(self):
        for name, cls in (("scene", Scene), ("material", Material), ("physics", Physics),
                          ("numerics", Numerics)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__module__}.{cls.__name__}, "
                                 f"got {type(getattr(self, name)).__name__}")
        _set(self, "t_handoff", float(positive(self.t_handoff, "s", "t_handoff")))
        times = to_si(self.output_times, "s", "output_times")
        times = tuple(float(t) for t in ([times] if isinstance(times, float) else list(times)))
        for t in times:
            if not (0.0 < t <= self.t_handoff):
                raise ValueError(f"output_times must lie in (0, t_handoff = {self.t_handoff:g}] s, "
                                 f"got {t:g}")
        if list(times) != sorted(set(times)):
            raise ValueError("output_times must be strictly increasing")
        _set(self, "output_times", times)
        _set(self, "seed", _int(self.seed, "seed", 0, 2**63 - 1))
        _set(self, "checkpoint_interval",
             float(positive(self.checkpoint_interval, "s", "checkpoint_interval")))

    # ------------------------------------------------------------------ TOML
    def to_dict(self) -> dict:
        """Nested plain dict (None values dropped: TOML has no null)."""
        def clean(d):
            return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()
                    if v is not None}
        return {
            "scene": clean(dataclasses.asdict(self.scene)),
            "material": clean(self.material.to_dict()),
            "physics": clean(dataclasses.asdict(self.physics)),
            "numerics": clean(dataclasses.asdict(self.numerics)),
            "run": {"t_handoff": self.t_handoff, "output_times": list(self.output_times),
                    "seed": self.seed, "checkpoint_interval": self.checkpoint_interval},
        }

    @classmethod
    def from_dict(cls, doc: dict) -> "FragmentationConfig":
        """Build from the nested dict of :meth:`to_dict` (missing keys take defaults)."""
        known = {"scene", "material", "physics", "numerics", "run"}
        unknown = sorted(set(doc) - known)
        if unknown:
            raise ValueError(f"unknown configuration table(s): {', '.join(unknown)} "
                             f"(allowed: {', '.join(sorted(known))})")
        kwargs = {}
        for name, sub in (("scene", Scene), ("physics", Physics), ("numerics", Numerics)):
            if name in doc:
                kwargs[name] = sub(**_checked(doc[name], sub, name))
        if "material" in doc:
            kwargs["material"] = Material.from_dict(doc["material"])
        if "run" in doc:
            run = dict(doc["run"])
            allowed = {"t_handoff", "output_times", "seed", "checkpoint_interval"}
            bad = sorted(set(run) - allowed)
            if bad:
                raise ValueError(f"unknown parameter(s) in [run]: {', '.join(bad)} "
                                 f"(allowed: {', '.join(sorted(allowed))})")
            if "output_times" in run:
                run["output_times"] = tuple(run["output_times"])
            kwargs.update(run)
        return cls(**kwargs)

    def to_toml(self) -> str:
        """The complete configuration as TOML text."""
        lines = ["# asteroid-breakups: fragmentation-phase configuration (SI units, angles in deg)"]
        for table, values in self.to_dict().items():
            lines.append(f"\n[{table}]")
            for key, value in values.items():
                lines.append(f"{key} = {_toml_value(value)}")
        return "\n".join(lines) + "\n"

    @classmethod
    def from_toml(cls, source) -> "FragmentationConfig":
        """Read a TOML file (path) or TOML text (a string containing a newline)."""
        if isinstance(source, str) and "\n" in source:
            text, where = source, "<text>"
        else:
            where = str(source)
            text = read_text(source, "a TOML configuration")
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{where}: not valid TOML: {exc}") from None
        try:
            return cls.from_dict(doc)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{where}: {exc}") from None

    def write_toml(self, path) -> None:
        Path(path).write_text(self.to_toml())

    def replace(self, **changes) -> "FragmentationConfig":
        return dataclasses.replace(self, **changes)


def _checked(values: dict, cls, table: str) -> dict:
    allowed = {f.name for f in dataclasses.fields(cls)}
    bad = sorted(set(values) - allowed)
    if bad:
        raise ValueError(f"unknown parameter(s) in [{table}]: {', '.join(bad)} "
                         f"(allowed: {', '.join(sorted(allowed))})")
    out = dict(values)
    if "criteria" in out:
        out["criteria"] = tuple(out["criteria"])
    return out


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


__all__ = ["Scene", "Physics", "Numerics", "FragmentationConfig", "CRITERIA"]
