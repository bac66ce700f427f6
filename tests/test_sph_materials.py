"""sph.fragmentation.materials: Table 1 basalt, validation of material files, derived elastic constants."""
import math

import numpy as np
import pytest

from sph.fragmentation import materials as M
from sph.fragmentation.materials import Material, basalt

BASALT_TOML = """\
[material]
name = "basalt"
density = 2700.0
bulk_modulus = 2.67e10
tillotson_B = 2.67e10
sublimation_energy = 4.87e8
incipient_vaporization = 4.72e6
complete_vaporization = 1.82e7
shear_modulus = 2.27e10
elasticity_limit = 3.5e9
weibull_k = 4.0e35
weibull_m = 9.0
tillotson_a = 0.5
tillotson_b = 1.5
tillotson_alpha = 5.0
tillotson_beta = 5.0
"""


def test_basalt_is_table_1():
    m = basalt()
    assert m.name == "basalt"
    assert (m.density, m.bulk_modulus, m.tillotson_B) == (2700.0, 2.67e10, 2.67e10)
    assert (m.sublimation_energy, m.incipient_vaporization, m.complete_vaporization) == (4.87e8, 4.72e6, 1.82e7)
    assert (m.shear_modulus, m.elasticity_limit) == (2.27e10, 3.5e9)
    assert (m.weibull_k, m.weibull_m) == (4.0e35, 9.0)   # k = 4e29 cm^-3 in SI
    assert (m.tillotson_a, m.tillotson_b, m.tillotson_alpha, m.tillotson_beta) == (0.5, 1.5, 5.0, 5.0)
    assert m.melt_energy == 3.4e6


def test_derived_elastic_constants():
    # REFERENCE-FACTS: c_l = 4593.3, bulk 3144.7, shear 2899.6 m/s, E = 5.306e10 Pa, nu = 0.169
    m = basalt()
    assert m.longitudinal_sound_speed == pytest.approx(4593.3, abs=0.05)
    assert m.bulk_sound_speed == pytest.approx(3144.7, abs=0.05)
    assert m.shear_sound_speed == pytest.approx(2899.6, abs=0.05)
    assert m.young_modulus == pytest.approx(5.306e10, rel=1e-4)
    assert m.poisson_ratio == pytest.approx(0.169, abs=5e-4)
    # E = 2 mu (1 + nu): the two derived constants are mutually consistent
    assert m.young_modulus == pytest.approx(2 * m.shear_modulus * (1 + m.poisson_ratio), rel=1e-12)


def test_as_array_layout():
    m = basalt()
    a = m.as_array()
    assert a.dtype == np.float64 and a.shape == (M.N_PARAMS,)
    assert a[M.RHO0] == 2700.0 and a[M.TIL_A] == 2.67e10 and a[M.TIL_B] == 2.67e10
    assert a[M.U0] == 4.87e8 and a[M.U_IV] == 4.72e6 and a[M.U_CV] == 1.82e7
    assert a[M.MU] == 2.27e10 and a[M.Y0] == 3.5e9
    assert a[M.WEIBULL_K] == 4.0e35 and a[M.WEIBULL_M] == 9.0
    assert (a[M.TIL_a], a[M.TIL_b], a[M.TIL_ALPHA], a[M.TIL_BETA]) == (0.5, 1.5, 5.0, 5.0)
    assert a[M.U_MELT] == 3.4e6
    assert a[M.CS_MIN] == pytest.approx(0.25 * math.sqrt(2.67e10 / 2700.0))
    assert a[M.C_LONG] == pytest.approx(4593.3, abs=0.05)
    assert a[M.C_BULK] == pytest.approx(3144.7, abs=0.05)
    assert a[M.YOUNG] == pytest.approx(5.306e10, rel=1e-4)


def test_from_toml_round_trip(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(BASALT_TOML)
    assert Material.from_toml(p) == basalt()
    assert Material.from_dict(basalt().to_dict()) == basalt()


@pytest.mark.parametrize("key", M.REQUIRED)
def test_missing_key_is_named(tmp_path, key):
    lines = [ln for ln in BASALT_TOML.splitlines() if not ln.startswith(key + " ")]
    p = tmp_path / "m.toml"
    p.write_text("\n".join(lines))
    with pytest.raises(ValueError, match=key):
        Material.from_toml(p)


@pytest.mark.parametrize("key,value", [("shear_modulus", 0.0), ("density", -1.0),
                                       ("weibull_m", float("nan")), ("melt_energy", -3.0)])
def test_non_positive_is_named(key, value):
    d = basalt().to_dict()
    d[key] = value
    with pytest.raises(ValueError, match=key):
        Material.from_dict(d)


def test_other_bad_input():
    d = basalt().to_dict()
    with pytest.raises(ValueError, match="complete_vaporization"):
        Material.from_dict({**d, "complete_vaporization": 1e6})
    with pytest.raises(ValueError, match="youngs"):
        Material.from_dict({**d, "youngs": 1.0})
    with pytest.raises(ValueError, match="density"):
        Material.from_dict({**d, "density": "heavy"})


def test_file_without_material_table(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text("[sph]\nx = 1\n")
    with pytest.raises(ValueError, match=r"\[material\]"):
        Material.from_toml(p)


def test_quantities_are_converted():
    import astropy.units as u
    d = basalt().to_dict()
    d["density"] = 2.7 * u.g / u.cm**3
    d["weibull_k"] = 4.0e29 / u.cm**3          # Table 1 in cgs
    d["sublimation_energy"] = 4.87e12 * u.erg / u.g
    m = Material.from_dict(d)
    assert m.density == pytest.approx(2700.0)
    assert m.weibull_k == pytest.approx(4.0e35)
    assert m.sublimation_energy == pytest.approx(4.87e8)
    with pytest.raises(ValueError, match="shear_modulus"):
        Material.from_dict({**d, "shear_modulus": 3.0 * u.m})
