"""Material parameters of the fragmentation phase (Table 1 of Sevecek et al. 2017).

A :class:`Material` holds the Tillotson, elastic, plastic and Weibull parameters of one
body material in SI units. The numba kernels in :mod:`sph.fragmentation.eos`, :mod:`sph.fragmentation.rheology` and
:mod:`sph.fragmentation.damage` do not take the dataclass: they take the float64 vector returned by
:meth:`Material.as_array`, indexed by the module-level constants below.

Index constants of :meth:`Material.as_array` (all SI):

==============  ==============================================================
``RHO0``        density at zero pressure rho0 [kg m^-3]
``TIL_A``       Tillotson linear term (bulk modulus) A [Pa]
``TIL_B``       Tillotson non-linear term B [Pa]
``U0``          sublimation energy u0 [J kg^-1]
``U_IV``        energy of incipient vaporisation u_iv [J kg^-1]
``U_CV``        energy of complete vaporisation u_cv [J kg^-1]
``MU``          shear modulus mu [Pa]
``Y0``          von Mises elasticity limit Y0 [Pa]
``WEIBULL_K``   Weibull coefficient k [m^-3]
``WEIBULL_M``   Weibull exponent m [1]
``TIL_a``       Tillotson a [1]
``TIL_b``       Tillotson b [1]
``TIL_ALPHA``   Tillotson alpha [1]
``TIL_BETA``    Tillotson beta [1]
``U_MELT``      specific melt energy of the yield softening [J kg^-1]
``CS_MIN``      sound-speed floor of the Tillotson EOS [m s^-1] (derived, see below)
``C_LONG``      longitudinal sound speed sqrt((A + 4 mu / 3) / rho0) [m s^-1] (derived)
``C_BULK``      bulk sound speed sqrt(A / rho0) [m s^-1] (derived)
``YOUNG``       Young's modulus E = 9 A mu / (3 A + mu) [Pa] (derived)
``COHESION``    Drucker-Prager cohesion Y_c, the intact shear strength at P = 0 [Pa]
``MU_I``        Drucker-Prager internal friction of intact rock mu_i [1]
``MU_D``        Drucker-Prager friction of fully damaged rock mu_d [1]
==============  ==============================================================

``N_PARAMS`` is the length of the vector.

Defaults of the optional parameters:

- ``melt_energy`` = 3.4e6 J/kg, the basalt melt energy used with the von Mises softening
  Y = Y0 (1 - u/u_melt) by OpenSPH (Sevecek et al. 2019, A&A 629, A122, the successor
  code of this paper; same softening as Benz & Asphaug 1994 / Jutzi 2015). It is
  below u_iv = 4.72e6 J/kg, so basalt loses its shear strength before it starts to
  vaporise.
- ``cs_floor_fraction`` = 0.25: the Tillotson sound speed is floored at
  ``cs_floor_fraction * sqrt(A / rho0)`` (786 m/s for basalt), see :func:`sph.fragmentation.eos.tillotson`.
- ``cohesion`` = 9e7 Pa, ``internal_friction`` = 2.0, ``dry_friction`` = 0.8: the
  pressure-dependent strength of Collins et al. (2004, MAPS 39, 217) used only with
  ``physics.yield_criterion = "drucker_prager"`` (:func:`sph.fragmentation.rheology.drucker_prager_yield`);
  the values are OpenSPH's defaults for rock (its ``rheology.cohesion``,
  ``internal_friction``, ``dry_friction``), within Collins et al.'s ranges for
  crystalline rock (mu_i 1-2, mu_d 0.6-0.8). The von Mises limit Y_M of that model is
  ``elasticity_limit``.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from breakups.settings import Settings, number, read_toml, text

RHO0 = 0
TIL_A = 1
TIL_B = 2
U0 = 3
U_IV = 4
U_CV = 5
MU = 6
Y0 = 7
WEIBULL_K = 8
WEIBULL_M = 9
TIL_a = 10
TIL_b = 11
TIL_ALPHA = 12
TIL_BETA = 13
U_MELT = 14
CS_MIN = 15
C_LONG = 16
C_BULK = 17
YOUNG = 18
COHESION = 19
MU_I = 20
MU_D = 21
N_PARAMS = 22

#: The required keys of a ``[material]`` table, in the order of the index constants.
REQUIRED = (
    "density", "bulk_modulus", "tillotson_B", "sublimation_energy",
    "incipient_vaporization", "complete_vaporization", "shear_modulus",
    "elasticity_limit", "weibull_k", "weibull_m", "tillotson_a", "tillotson_b",
    "tillotson_alpha", "tillotson_beta",
)

#: SI unit of every numeric parameter (astropy Quantities are converted to these).
UNITS = {
    "density": "kg m-3", "bulk_modulus": "Pa", "tillotson_B": "Pa",
    "sublimation_energy": "J kg-1", "incipient_vaporization": "J kg-1",
    "complete_vaporization": "J kg-1", "shear_modulus": "Pa", "elasticity_limit": "Pa",
    "weibull_k": "m-3", "weibull_m": "", "tillotson_a": "", "tillotson_b": "",
    "tillotson_alpha": "", "tillotson_beta": "", "melt_energy": "J kg-1",
    "cs_floor_fraction": "", "cohesion": "Pa", "internal_friction": "", "dry_friction": "",
}

DEFAULT_MELT_ENERGY = 3.4e6
DEFAULT_CS_FLOOR_FRACTION = 0.25
DEFAULT_COHESION = 9.0e7
DEFAULT_INTERNAL_FRICTION = 2.0
DEFAULT_DRY_FRICTION = 0.8

#: Optional keys of ``[material]`` (positive floats with defaults).
OPTIONAL = ("melt_energy", "cs_floor_fraction", "cohesion", "internal_friction", "dry_friction")


def _required(key: str):
    """A required material parameter: a float > 0 in its unit of :data:`UNITS`."""
    return number(dataclasses.MISSING, UNITS[key], low=0.0, low_open=True)


@dataclass(frozen=True)
class Material(Settings):
    """Parameters of one material, SI units; field names are the keys of ``[material]``.

    Construct it directly, with :meth:`from_dict` or :meth:`from_toml`; every parameter must be
    finite and > 0 (a ValueError names it otherwise). Numbers are SI (:data:`UNITS`); astropy
    Quantities and strings with a unit ("2.7 g/cm3") are converted.
    """

    TABLE: ClassVar[str] = "material"

    density: float = _required("density")
    bulk_modulus: float = _required("bulk_modulus")
    tillotson_B: float = _required("tillotson_B")
    sublimation_energy: float = _required("sublimation_energy")
    incipient_vaporization: float = _required("incipient_vaporization")
    complete_vaporization: float = _required("complete_vaporization")
    shear_modulus: float = _required("shear_modulus")
    elasticity_limit: float = _required("elasticity_limit")
    weibull_k: float = _required("weibull_k")
    weibull_m: float = _required("weibull_m")
    tillotson_a: float = _required("tillotson_a")
    tillotson_b: float = _required("tillotson_b")
    tillotson_alpha: float = _required("tillotson_alpha")
    tillotson_beta: float = _required("tillotson_beta")
    name: str = text("material")
    melt_energy: float = number(DEFAULT_MELT_ENERGY, UNITS["melt_energy"], low=0.0, low_open=True)
    cs_floor_fraction: float = number(DEFAULT_CS_FLOOR_FRACTION, low=0.0, high=1.0, low_open=True)
    cohesion: float = number(DEFAULT_COHESION, UNITS["cohesion"], low=0.0, low_open=True)
    internal_friction: float = number(DEFAULT_INTERNAL_FRICTION, low=0.0, low_open=True)
    dry_friction: float = number(DEFAULT_DRY_FRICTION, low=0.0, low_open=True)

    def _check(self):
        if self.complete_vaporization <= self.incipient_vaporization:
            raise ValueError(
                "material.complete_vaporization must exceed material.incipient_vaporization "
                f"({self.complete_vaporization:g} <= {self.incipient_vaporization:g} J/kg)")
        if self.cohesion >= self.elasticity_limit:
            raise ValueError("material.cohesion must be below material.elasticity_limit "
                             f"({self.cohesion:g} >= {self.elasticity_limit:g} Pa)")

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_toml(cls, path) -> "Material":
        """Read the ``[material]`` table of a TOML file (see data/basalt_sevecek2017.toml)."""
        doc, where = read_toml(path)
        if "material" not in doc:
            raise ValueError(f"{where}: no [material] table")
        try:
            return cls.from_dict(doc["material"])
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None

    # ------------------------------------------------------------------ derived
    @property
    def bulk_sound_speed(self) -> float:
        """c_b = sqrt(A / rho0) [m/s]."""
        return math.sqrt(self.bulk_modulus / self.density)

    @property
    def longitudinal_sound_speed(self) -> float:
        """c_l = sqrt((A + 4 mu / 3) / rho0) [m/s] (P wave)."""
        return math.sqrt((self.bulk_modulus + 4.0 * self.shear_modulus / 3.0) / self.density)

    @property
    def shear_sound_speed(self) -> float:
        """c_s = sqrt(mu / rho0) [m/s] (S wave)."""
        return math.sqrt(self.shear_modulus / self.density)

    @property
    def young_modulus(self) -> float:
        """E = 9 K mu / (3 K + mu) [Pa] with K = A."""
        K, mu = self.bulk_modulus, self.shear_modulus
        return 9.0 * K * mu / (3.0 * K + mu)

    @property
    def poisson_ratio(self) -> float:
        """nu = (3 K - 2 mu) / (2 (3 K + mu)) [1]."""
        K, mu = self.bulk_modulus, self.shear_modulus
        return (3.0 * K - 2.0 * mu) / (2.0 * (3.0 * K + mu))

    @property
    def sound_speed_floor(self) -> float:
        """Floor of the Tillotson sound speed, cs_floor_fraction * sqrt(A / rho0) [m/s]."""
        return self.cs_floor_fraction * self.bulk_sound_speed

    def as_array(self) -> np.ndarray:
        """float64 vector for the numba kernels, indexed by the module constants."""
        a = np.empty(N_PARAMS, dtype=np.float64)
        for i, key in enumerate(REQUIRED):
            a[i] = getattr(self, key)
        a[U_MELT] = self.melt_energy
        a[CS_MIN] = self.sound_speed_floor
        a[C_LONG] = self.longitudinal_sound_speed
        a[C_BULK] = self.bulk_sound_speed
        a[YOUNG] = self.young_modulus
        a[COHESION] = self.cohesion
        a[MU_I] = self.internal_friction
        a[MU_D] = self.dry_friction
        return a


def basalt() -> Material:
    """Basalt of Table 1 (data/basalt_sevecek2017.toml)."""
    from breakups.datafiles import data_path

    return Material.from_toml(data_path("basalt_sevecek2017.toml"))
