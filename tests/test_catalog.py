"""Fragment catalogs (Section 3): provenance of every SPH particle, the largest-remnant
criterion, speeds with outliers removed, directions in the impact plane, SFD fits, HDF5."""
from __future__ import annotations

import math

import numpy as np
import pytest

import sph
from sph.catalog.fragments import (Catalog, CatalogSettings, ImpactGeometry, build_catalog, largest_remnant_exists,
                         read_catalog)
from sph.handoff import handoff
from sph.reaccumulation.nbody import Reaccumulation, ReaccumulationSettings
from sph.synthetic import synthetic_breakup


@pytest.fixture(scope="module")
def run():
    st = synthetic_breakup(2000, "catastrophic", seed=4, impactor_particles=40)
    h = handoff(st)
    r = Reaccumulation(h.bodies, ReaccumulationSettings(n_steps=3000, cutoff_factor=8.0)).run()
    return st, h, r, build_catalog(st, h, r, config={"note": "test"}, meta={"seed": 4})


def test_every_particle_is_traced_to_one_fragment(run):
    st, h, r, cat = run
    assert cat.n_fragments == len(r.bodies) + r.escaped["id"].size
    pf = cat.particle_fragment
    assert np.all(pf >= 0)  # no vapour in this scene
    mass_from_particles = np.bincount(pf, weights=st.m, minlength=cat.n_fragments)
    assert np.allclose(mass_from_particles, cat.mass, rtol=1e-12)
    assert np.allclose(cat.mass_target + cat.mass_impactor, cat.mass, rtol=1e-12)
    assert cat.n_particles.sum() == st.n
    assert cat.n_impactor_particles.sum() == 40 and cat.impactor_mass == pytest.approx(st.m[st.body == 1].sum())
    assert np.all(np.diff(cat.mass) <= 0)  # sorted, largest first
    assert np.allclose(cat.diameter, 2 * np.cbrt(3 * cat.mass / (4 * np.pi * 2700.0)), rtol=1e-12)
    # barycentric frame
    xc, vc = cat.barycentre()
    assert np.linalg.norm(vc) < 1e-12 * np.max(np.linalg.norm(cat.velocity, axis=1))
    assert np.linalg.norm(xc) < 1e-9 * np.max(np.linalg.norm(cat.position, axis=1))


def test_largest_remnant_criterion():
    rng = np.random.default_rng(0)
    # a pure power law N(>D) ~ D^-2.5 has no gap at the top
    D = np.sort((1.0 - rng.random(400)) ** (-1 / 2.5))[::-1] * 100.0
    m = D ** 3
    assert not largest_remnant_exists(D, m, m.sum())
    # the same fragments plus a body three times larger than the extrapolation
    D2 = np.concatenate([[3.0 * D[0] * 2 ** (1 / 2.5)], D])
    m2 = D2 ** 3
    assert largest_remnant_exists(D2, m2, m2.sum() * 10)
    # half the mass in one body: always a largest remnant; a single body too
    assert largest_remnant_exists([10.0, 9.9, 9.8], [0.5, 0.2, 0.2], 1.0)
    assert largest_remnant_exists([5.0], [1.0], 1.0)
    # a largest remnant twice the diameter of a large second body, over a shallow top of the
    # SFD that makes the extrapolation through ranks 2-11 overshoot (real SPH output, N = 1e4)
    D3 = np.array([7569, 3169, 3056, 2637, 2593, 2400, 2379, 2359, 2342, 1724, 1639, 1589.0])
    assert not largest_remnant_exists(D3, D3 ** 3, (D3 ** 3).sum() * 3, second_gap_factor=np.inf, remnant_fraction=1.0)
    assert largest_remnant_exists(D3, D3 ** 3, (D3 ** 3).sum() * 3)
    # 1.9 times the second body's diameter, holding 38 % of the mass (real SPH output, 1e5)
    D4 = np.concatenate([[1.93 * D3[1]], D3[1:]])
    M4 = D4 ** 3
    assert largest_remnant_exists(D4, M4, M4[0] / 0.38)
    assert not largest_remnant_exists(D4, M4, M4[0] / 0.38, remnant_fraction=0.5)
    # few fragments: D1 / D2 against the factor
    assert not largest_remnant_exists([10.0, 9.0, 8.0], [1.0, 0.7, 0.5], 10.0)
    assert largest_remnant_exists([20.0, 9.0, 8.0], [8.0, 0.7, 0.5], 30.0)


def _catalog(mass, velocity, settings=CatalogSettings(), total=None, n_particles=None):
    """A catalog of spheres of 2700 kg/m^3; by default the lightest body is one particle and the
    others hold mass / (lightest mass) particles."""
    mass = np.asarray(mass, float)
    n = mass.size
    if n_particles is None:
        n_particles = np.maximum(np.rint(mass / mass.min()), 1).astype(np.int64)
    d = 2 * np.cbrt(3 * mass / (4 * np.pi * 2700.0))
    return Catalog(mass=mass, diameter=d, position=np.zeros((n, 3)), velocity=np.asarray(velocity, float),
                   n_particles=np.asarray(n_particles), n_target_particles=np.asarray(n_particles),
                   n_impactor_particles=np.zeros(n, int), mass_target=mass, mass_impactor=0 * mass,
                   escaped=np.zeros(n, bool), t_escape=np.full(n, np.nan), total_mass=total or mass.sum(),
                   target_mass=total or mass.sum(), impactor_mass=0.0, vapour_mass=0.0, settings=settings)


def test_speeds_outliers_and_directions():
    # LR at rest, fragments moving at 10 m/s in known directions, two outliers at 3 km/s
    mass = np.array([1e16] + [1e9] * 8)
    ang = np.array([2.5, 47.5, 92.5, 93.0, 182.5, 272.5])
    v = np.zeros((9, 3))
    v[1:7, 0] = 10 * np.cos(np.radians(ang))
    v[1:7, 1] = 10 * np.sin(np.radians(ang))
    v[7] = [-3000.0, 0, 0]
    v[8] = [0, 0, 3000.0]
    v -= (mass[:, None] * v).sum(0) / mass.sum()  # barycentric
    cat = _catalog(mass, v)
    assert cat.largest_remnant_exists
    sp = cat.ejection_speeds()
    assert sp.size == 6 and np.allclose(sp, 10.0, rtol=1e-4)
    assert cat.ejection_speeds(with_outliers=True).size == 8
    edges, counts = cat.speed_histogram()
    assert counts.sum() == 6 and edges[-1] == pytest.approx(1000.0)
    edges, counts = cat.angle_histogram()
    assert edges.size == 73 and counts.sum() == 6
    assert counts[0] == 1 and counts[9] == 1 and counts[18] == 2 and counts[36] == 1 and counts[54] == 1
    # a geometry with the projectile along +y: directions measured from -y towards +x... (rotated)
    g = ImpactGeometry(direction=(0.0, 1.0, 0.0), offset=(1.0, 0.0, 0.0))
    assert g.angles([[0.0, -1.0, 0.0]])[0] == pytest.approx(0.0)
    assert g.angles([[0.0, 1.0, 0.0]])[0] == pytest.approx(180.0)
    assert g.angles([[1.0, 0.0, 0.0]])[0] == pytest.approx(90.0)
    with pytest.raises(ValueError, match="parallel"):
        ImpactGeometry(direction=(1, 0, 0), offset=(2, 0, 0))
    with pytest.raises(ValueError, match="angle_bin"):
        CatalogSettings(angle_bin=7.0)


def test_power_law_fit_recovers_the_slope():
    rng = np.random.default_rng(2)
    q = -2.2
    d = np.sort((1.0 - rng.random(3000)) ** (1 / q))[::-1] * 200.0  # N(>D) ~ D^q above 200 m
    m = 2700.0 * np.pi / 6 * d ** 3
    lr = 50 * m.sum()
    cat = _catalog(np.concatenate([[lr], m]), np.zeros((d.size + 1, 3)))
    assert cat.largest_remnant_exists
    f = cat.fits()
    assert abs(f["power_law"].q - q) < 0.15
    assert not isinstance(f["two_slope"], str)
    s = cat.summary()
    assert s["M_lr/M_tot"] == pytest.approx(lr / cat.total_mass)
    assert s["M_lf/M_tot"] == pytest.approx(m[0] / cat.total_mass)


def test_no_fit_when_every_fragment_is_below_the_fit_window():
    """A largest remnant and single particles only: the fit is left out with the reason, not a
    fits.sfd window error."""
    mass = np.array([1e16] + [1e9] * 20)
    cat = _catalog(mass, np.zeros((21, 3)))
    f = cat.fits()
    assert f["power_law"] == f["two_slope"]
    assert f["power_law"].startswith("no fragment of >= 8 particles besides the largest remnant")


def test_catalog_round_trips_through_hdf5(run, tmp_path):
    st, h, r, cat = run
    path = cat.write(tmp_path / "cat.h5")
    back = sph.read_catalog(path)
    for k in ("mass", "diameter", "position", "velocity", "n_particles", "n_target_particles",
              "n_impactor_particles", "mass_target", "mass_impactor", "escaped", "particle_fragment"):
        assert np.array_equal(getattr(back, k), getattr(cat, k)), k
    assert np.array_equal(back.t_escape, cat.t_escape, equal_nan=True)
    assert back.largest_remnant_fraction == cat.largest_remnant_fraction or (
        math.isnan(back.largest_remnant_fraction) and math.isnan(cat.largest_remnant_fraction))
    assert back.largest_fragment_fraction == cat.largest_fragment_fraction
    assert back.config == {"note": "test"} and back.meta["seed"] == 4
    assert back.settings == cat.settings
    assert np.array_equal(back.tables["merges"]["absorbed"], r.merges["absorbed"])
    assert back.tables["handoff_conditions"]["satisfied"].tolist() == [1, 1, 1, 1]
    assert back.meta["code_version"]
    # the derived products stored are those recomputed from the arrays
    import h5py

    with h5py.File(path) as f:
        assert np.array_equal(f["derived/speed_counts"][()], back.speed_histogram()[1])
        assert np.array_equal(f["derived/sfd_number"][()], back.sfd().number)
    with pytest.raises(ValueError, match="not a fragment catalog"):
        import h5py as _h

        with _h.File(tmp_path / "x.h5", "w") as f:
            f.attrs["format"] = "something else"
        read_catalog(tmp_path / "x.h5")


def test_plots_are_written(run, tmp_path):
    cat = run[3]
    paths = cat.plot_all(tmp_path / "c")
    assert [p.name for p in paths] == ["c_sfd.png", "c_speeds.png", "c_angles.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000


def test_fit_window_starts_at_eight_mean_particles_despite_light_impactor_particles():
    # a largest remnant of 1000 particles, 50 single target particles and 200 single impactor
    # particles 20x lighter: the resolution limit is 8 mean particles, above a single target
    # particle (a median over fragments would pick the impactor particle and fit single particles)
    m = 1e11
    mass = np.array([1000 * m] + [m] * 50 + [m / 20] * 200)
    n = np.array([1000] + [1] * 250)
    cat = _catalog(mass, np.zeros((mass.size, 3)), n_particles=n)
    mean = mass.sum() / n.sum()
    d_min, d_max = cat.fit_window()
    assert d_min == pytest.approx(2 * np.cbrt(3 * 8 * mean / (4 * np.pi * 2700.0)), rel=1e-9)
    assert d_min > cat.diameter[1] and d_max == pytest.approx(cat.diameter[1])
