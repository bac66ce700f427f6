"""fits.relations: Eqs. (21)-(24) of Sevecek et al. (2017), Morbidelli et al. (2009), the registry."""
import math

import numpy as np
import pytest

from fits import relations
from fits.relations import SEVECEK2017_RANGES, Relation


def test_sevecek2017_by_hand_at_x1_v5():
    rel = relations.get("sevecek2017")
    v = 5.0  # km/s
    assert rel.largest_remnant(1.0, 5e3) == pytest.approx(1 / (1 + (0.6 + 56 * math.exp(-v))), rel=1e-12)
    assert rel.largest_fragment(1.0, 5e3) == pytest.approx(1 / (0.24 * v**3 + math.exp(-0.3 * v) + 11 + 2 * v), rel=1e-12)
    assert rel.slope(1.0, 5e3) == pytest.approx(-12.3 + 0.75 * v + (11.5 - v) * math.exp(-5e-3) / 1.1, rel=1e-12)
    assert rel.constant(1.0, 5e3) == pytest.approx(0.9 + 2.3 * math.exp(-0.35 * v) + (1.3 - 0.1 * v), rel=1e-12)


def test_sevecek2017_by_hand_at_x01_v3():
    rel = relations.get("sevecek2017")
    x, v = 0.1, 3.0
    lr = 1 / (1 + (0.6 + 56 * math.exp(-v)) * x ** (0.8 + 8 * math.exp(-0.7 * v)))
    lf = 1 / (0.24 * v**3 * x ** (-0.6 - 2 * math.exp(-0.3 * v)) + math.exp(-0.3 * v) * x + 11 + 2 * v)
    assert rel.largest_remnant(x, 3e3) == pytest.approx(lr, rel=1e-12)
    assert rel.largest_fragment(x, 3e3) == pytest.approx(lf, rel=1e-12)


@pytest.mark.parametrize("x", [0.1, 5.0])
@pytest.mark.parametrize("v", [3.0, 6.0])
def test_slopes_by_hand_off_x1(x, v):
    sev = -12.3 + 0.75 * v + (11.5 - v) * math.exp(-5e-3 * x) / (1 + 0.1 * x**-0.4)
    assert relations.get("sevecek2017").slope(x, v * 1e3) == pytest.approx(sev, rel=1e-12)
    mor = -10 + 7 * x**0.4 * math.exp(-x / 7)
    assert relations.get("morbidelli2009").slope(x, v * 1e3) == pytest.approx(mor, rel=1e-12)


def test_morbidelli2009_by_hand():
    rel = relations.get("morbidelli2009")
    assert rel.largest_remnant(0.5, 5e3) == pytest.approx(0.75)
    assert rel.largest_remnant(2.0, 5e3) == pytest.approx(0.15)
    assert rel.largest_remnant(3.0, 5e3) == 0.0  # past 1 + 0.5/0.35: no largest remnant
    assert not rel.has_largest_remnant(3.0, 5e3)
    assert rel.largest_fragment(4.0, 5e3) == pytest.approx(8e-3 * 4 * math.exp(-1))
    assert rel.slope(1.0, 5e3) == pytest.approx(-10 + 7 * math.exp(-1 / 7))
    with pytest.raises(NotImplementedError, match="constant"):
        rel.constant(1.0, 5e3)


#: (Q/Q*_D, M_lr/M_tot, M_lf/M_tot) that the Boulder code's ucrm_ejecta_mass (github.com/
#: miroslavbroz/boulder 6162461) returns for a 958.8 km main-belt target (above 100 km: its
#: large-body branch) hit by 426-1098 km projectiles (test_flora inputs), printed to 6 digits.
BOULDER_LARGE_TARGET = [(0.336042, 0.831979, 0.168640e-2), (0.495104, 0.752448, 0.282715e-2),
                        (1.04747, 0.483385, 0.708984e-2), (2.10303, 0.113939, 0.128549e-1),
                        (2.90430, 0.0, 0.137723e-1)]


@pytest.mark.parametrize("x, lr, lf", BOULDER_LARGE_TARGET)
def test_vernazza2018_against_the_boulder_code(x, lr, lf):
    rel = relations.get("vernazza2018")
    assert rel.largest_fragment(x, 5e3) == pytest.approx(lf, rel=2e-5)
    assert rel.largest_remnant(x, 5e3) == pytest.approx(lr, rel=2e-5, abs=1e-12)
    assert rel.slope(x, 5e3) == relations.get("morbidelli2009").slope(x, 5e3)
    if x < 1:    # below x = 1 Morbidelli et al.'s M_lf is larger (by 38-58 % here): not the same relation
        assert relations.get("morbidelli2009").largest_fragment(x, 5e3) > 1.3 * lf


@pytest.mark.parametrize("name", ["sevecek2017", "morbidelli2009", "vernazza2018"])
def test_limits_never_nan_and_mass_budget(name):
    rel = relations.get(name)
    x = np.concatenate([[0.0], np.logspace(-6, 4, 400)])
    for v in (1e3, 3e3, 5e3, 7e3, 1e4):
        lr, lf, q = rel.largest_remnant(x, v), rel.largest_fragment(x, v), rel.slope(x, v)
        assert np.all(np.isfinite(lr)) and np.all(np.isfinite(lf)) and np.all(np.isfinite(q))
        assert np.all((lr >= 0) & (lr <= 1)) and np.all(lf >= 0)
        assert np.all(lr + lf <= 1 + 1e-15)
        assert np.all(q < 0)
    assert rel.largest_remnant(0.0, 5e3) == 1.0
    assert rel.largest_fragment(0.0, 5e3) == 0.0


def test_supercatastrophic_has_no_largest_remnant():
    rel = relations.get("sevecek2017")
    assert rel.has_largest_remnant(0.1, 3e3)
    assert not rel.has_largest_remnant(10.0, 3e3)  # Eq. (24) > Eq. (23) at 3 km/s
    assert rel.has_largest_remnant(10.0, 7e3)


def test_speed_policies():
    clip = relations.get("sevecek2017")
    assert clip.largest_remnant(1.0, 1e4) == clip.largest_remnant(1.0, 7e3)
    assert clip.slope(1.0, 1e3) == clip.slope(1.0, 3e3)
    ext = relations.get("sevecek2017", v_policy="extrapolate")
    assert ext.largest_remnant(1.0, 1e4) != clip.largest_remnant(1.0, 1e4)
    strict = relations.get("sevecek2017", v_policy="raise")
    with pytest.raises(ValueError, match="v_imp outside the calibrated range"):
        strict.slope(1.0, 8e3)
    assert strict.slope(1.0, 5e3) == clip.slope(1.0, 5e3)
    xclip = relations.get("sevecek2017", x_policy="clip")
    assert xclip.largest_remnant(100.0, 5e3) == xclip.largest_remnant(20.0, 5e3)
    with pytest.raises(ValueError, match="x_policy"):
        relations.get("sevecek2017", x_policy="sometimes")
    with pytest.raises(ValueError, match="v_policy"):
        relations.get("sevecek2017", v_policy="never")
    assert list(clip.in_calibrated_range([0.001, 1.0, 1.0], [5e3, 5e3, 8e3])) == [False, True, False]


def test_vectorised_broadcast():
    rel = relations.get("sevecek2017")
    out = rel.slope(np.logspace(-2, 1, 7)[:, None], np.array([3e3, 5e3, 7e3])[None, :])
    assert out.shape == (7, 3)
    assert out[3, 1] == rel.slope(np.logspace(-2, 1, 7)[3], 5e3)


def test_bad_relation_inputs():
    rel = relations.get("sevecek2017")
    with pytest.raises(ValueError, match="x"):
        rel.slope(-1.0, 5e3)
    with pytest.raises(ValueError, match="v_imp"):
        rel.slope(1.0, 0.0)
    with pytest.raises(ValueError, match="v_imp"):
        rel.slope(1.0, np.nan)


def test_sampling_within_stated_ranges():
    base = relations.get("sevecek2017")
    rng = np.random.default_rng(42)
    draws = [base.sample(rng) for _ in range(200)]
    for field, (lo, hi) in SEVECEK2017_RANGES.items():
        vals = np.array([getattr(d.coefficients, field) for d in draws])
        assert np.all((vals >= lo) & (vals <= hi))
        assert vals.std() > 0.2 * (hi - lo) / math.sqrt(12)  # really spread over the range
    a = relations.get("sevecek2017").sample(np.random.default_rng(7))
    b = relations.get("sevecek2017").sample(np.random.default_rng(7))
    assert a.coefficients == b.coefficients
    lr = np.array([d.largest_remnant(1.0, 5e3) for d in draws])
    assert lr.min() < base.largest_remnant(1.0, 5e3) < lr.max()
    # the nominal fit stays the median of each coefficient (a plain uniform draw over the
    # skewed ranges would put the median of lf_a at 0.465); M_lf depends non-linearly on three
    # skewed coefficients, so its ensemble median is 12 % below nominal (38 % for the plain draw)
    many = [base.sample(rng) for _ in range(2000)]
    for field in SEVECEK2017_RANGES:
        med = np.median([getattr(d.coefficients, field) for d in many])
        nominal = getattr(base.coefficients, field)
        lo, hi = SEVECEK2017_RANGES[field]
        assert abs(med - nominal) < 0.06 * (hi - lo), field
    lf = np.median([d.largest_fragment(1.0, 5e3) for d in many])
    assert lf == pytest.approx(base.largest_fragment(1.0, 5e3), rel=0.2)


def test_digitised_fig4_points_within_relation_envelope(shared_data):
    """Every point digitised from Fig. 4 lies within the sevecek2017 curves for v = 3-7 km/s
    (masses within a factor 2, q within 0.5); morbidelli2009 misses the M_lf points (so the
    check discriminates). The first row of each file is a calibration point."""
    vs = np.linspace(3e3, 7e3, 41)
    sev, mor = relations.get("sevecek2017"), relations.get("morbidelli2009")
    for name, method, tol in (("Mlr", "largest_remnant", None), ("Mlf", "largest_fragment", None), ("q", "slope", 0.5)):
        x, y = np.loadtxt(shared_data(f"sevecek2017_Fig4_{name}.dat"))[1:].T
        curves = np.array([getattr(sev, method)(x, v) for v in vs])
        lo, hi = curves.min(0), curves.max(0)
        inside = (y >= lo - tol) & (y <= hi + tol) if tol else (y >= lo / 2) & (y <= hi * 2)
        assert inside.all(), f"{name}: {np.count_nonzero(~inside)} points outside"
        if name == "Mlf":
            m = mor.largest_fragment(x, 5e3)
            assert np.mean((y >= m / 2) & (y <= m * 2)) < 0.5


def test_registry():
    assert {"sevecek2017", "morbidelli2009"} <= set(relations.available())
    with pytest.raises(ValueError, match="unknown relation 'nope'; available: "):
        relations.get("nope")

    class Constant(Relation):
        name = "test-constant"

        def __init__(self, lr=0.9):
            self.lr = lr

        def largest_remnant(self, x, v_imp):
            return np.full(np.shape(x), self.lr)

        def largest_fragment(self, x, v_imp):
            return np.full(np.shape(x), 0.01)

        def slope(self, x, v_imp):
            return np.full(np.shape(x), -2.5)

        def constant(self, x, v_imp):
            return np.full(np.shape(x), 1.0)

    relations.register("test-constant", Constant, overwrite=True)
    assert relations.get("test-constant", lr=0.5).largest_remnant(np.ones(3), 5e3).tolist() == [0.5] * 3
    with pytest.raises(ValueError, match="already registered"):
        relations.register("test-constant", Constant)
    relations.register("test-instance", Constant(0.7), overwrite=True)
    assert relations.get("test-instance").largest_remnant(1.0, 5e3) == 0.7
    with pytest.raises(ValueError, match="takes no options"):
        relations.get("test-instance", lr=0.1)

    class Incomplete:
        def slope(self, x, v):
            return -2.0

    with pytest.raises(ValueError, match="lacks"):
        relations.register("test-incomplete", Incomplete())
    rel = relations.get("sevecek2017")
    assert relations.get(rel) is rel  # an object passes through


def test_import_relation_by_module_path():
    rel = relations.get("fits.relations:Morbidelli2009")
    assert rel.largest_remnant(0.5, 5e3) == pytest.approx(0.75)
    assert "fits.relations:Morbidelli2009" in relations.available()
    with pytest.raises(ValueError, match="cannot import relation"):
        relations.get("no_such_module_xyz:Thing")
