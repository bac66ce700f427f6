import astropy.units as u
import pytest

from sph.fragmentation.config import FragmentationConfig, Numerics, Physics, Scene


def test_defaults_follow_the_paper():
    c = FragmentationConfig()
    assert c.t_handoff == 10.0 and c.numerics.courant == 1.0
    assert (c.numerics.av_alpha, c.numerics.av_beta) == (1.5, 3.0)
    assert c.scene.D_pb == 1e4 and c.scene.n_target == 100_000 and c.material.name == "basalt"
    assert c.numerics.rotation_terms is True


def test_toml_round_trip_and_partial_files(tmp_path):
    c = FragmentationConfig(scene=Scene(q_eff_ratio=0.5, phi=30, n_target=5000),
                            output_times=(1.0, 2.5), seed=3,
                            numerics=Numerics(damage_limit=1e-12, criteria=("courant", "stress")))
    path = tmp_path / "c.toml"
    c.write_toml(path)
    assert FragmentationConfig.from_toml(path) == c
    partial = FragmentationConfig.from_toml("[scene]\nd_proj = 500.0\n[run]\nseed = 4\n")
    assert partial.scene.d_proj == 500.0 and partial.seed == 4 and partial.t_handoff == 10.0


def test_quantities_are_converted():
    s = Scene(D_pb=10 * u.km, d_proj=0.5 * u.km, v_imp=3 * u.km / u.s, phi=0.5 * u.rad)
    assert (s.D_pb, s.d_proj, s.v_imp) == (1e4, 500.0, 3e3)
    assert s.phi == pytest.approx(28.6479, rel=1e-5)
    assert FragmentationConfig(t_handoff=2 * u.min).t_handoff == 120.0


def test_projectile_from_energy_ratio():
    s = Scene(q_ratio=1.0)
    d = s.projectile_diameter()
    # Q = 0.5 (d/D)^3 v^2 = Q*_D(10 km) = 7.68e3 J/kg (Benz & Asphaug 1999, REFERENCE-FACTS)
    assert 0.5 * (d / 1e4) ** 3 * 5e3 ** 2 == pytest.approx(7.68e3, rel=5e-3)


@pytest.mark.parametrize("make, match", [
    (lambda: Scene(d_proj=1e3, phi=90.0), r"scene.phi must be in \[0, 90\)"),
    (lambda: Scene(d_proj=1e3, phi=-1.0), r"scene.phi"),
    (lambda: Scene(d_proj=-5.0), r"scene.d_proj must be finite and > 0 m, got -5"),
    (lambda: Scene(d_proj=1e3, D_pb=0.0), r"scene.D_pb"),
    (lambda: Scene(d_proj=1e3, n_target=0), r"scene.n_target must be an integer >= 1"),
    (lambda: Scene(d_proj=1e3, q_ratio=1.0), r"exactly one of d_proj"),
    (lambda: Scene(), r"exactly one of d_proj"),
    (lambda: Scene(d_proj=1e3, v_imp=5 * u.kg), r"scene.v_imp must be convertible to m/s"),
    (lambda: Numerics(courant=0.0), r"numerics.courant must be in"),
    (lambda: Numerics(criteria=("stress",)), r"must include 'courant'"),
    (lambda: Numerics(damage_rate_law="fast"), r"numerics.damage_rate_law must be one of"),
    (lambda: Physics(strength=False), r"physics.fracture needs physics.strength"),
    (lambda: FragmentationConfig(output_times=(20.0,)), r"output_times must lie in \(0, t_handoff"),
    (lambda: FragmentationConfig.from_toml("[scene]\nd_proj = 1.0\nsize = 3\n"), r"<text>: unknown key\(s\) size in \[scene\]"),
    (lambda: FragmentationConfig.from_toml("[material]\ndensity = 2700.0\n"), r"\[material\] is missing key\(s\): bulk_modulus"),
])
def test_bad_input_names_the_parameter(make, match):
    with pytest.raises(ValueError, match=match):
        make()
