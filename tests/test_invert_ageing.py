"""Synthetic families aged by the collisional model, and the inversion with the ageing in the loop."""
from pathlib import Path

import astropy.units as u
import numpy as np
import pytest

from collisional.ageing import age_family, family_bins, invert_aged
from collisional.bins import Grid, sphere_mass
from collisional.family import scaled_family
from collisional.family_data import load_sfd_library

REPO = Path(__file__).resolve().parents[1]

#: A small main-belt-like background (no shared data needed): a -2.5 power law of 1e6 bodies
#: above 1 km on bins of mass ratio 2, Benz & Asphaug (1999) basalt, P_i and v of the defaults.
BACKGROUND = {
    "grid": {"d_min": "10 m", "d_max": "300 km", "mass_ratio": 2.0},
    "numerics": {"dt_max": "20 Myr", "max_loss_fraction": 0.8, "target_loss_fraction": 0.5, "max_courant": 1.0},
    "fragments": {"relation": "sevecek2017"},
    "population": [{"name": "belt", "density": 2700, "qstar": "benz_asphaug_1999",
                    "initial": {"power_law": {"slope": -2.5, "number_at": 1e6, "diameter_at": "1 km",
                                              "d_max": "250 km"}}}],
}


@pytest.fixture(scope="module")
def durda(shared_data):
    return load_sfd_library(shared_data("durda2007_sfd"))


def test_family_bins_follow_the_expected_sfd_and_hold_the_parent_mass(durda):
    fam = scaled_family(durda["Basalt_5_45_1.8"], 0.5)
    grid = Grid.logarithmic(10.0, 300e3, mass_ratio=2.0)
    n, m = family_bins(fam, grid, 2700.0)
    cum = np.cumsum(n[::-1])[::-1]                         # N(>= lower edge of each bin)
    e = grid.edges[:-1]
    full = cum > 0
    ok = full & (e >= 1e3)
    expect = np.round(np.maximum(fam.curve.number(np.minimum(e, fam.largest_remnant)) - 1, 0)) + 1
    assert np.allclose(cum[ok], expect[ok])                # within rounding of the expected curve
    assert n[np.searchsorted(grid.edges, fam.largest_remnant) - 1] >= 1
    assert m.sum() <= sphere_mass(fam.d_pb, 2700.0) * (1 + 1e-12)
    assert m.sum() > 0.99 * sphere_mass(fam.d_pb, 2700.0)  # the tail is cut where the mass runs out
    with pytest.raises(ValueError, match="outside the run's grid"):
        family_bins(scaled_family(durda["Basalt_5_45_1.8"], 5.0), grid, 2700.0)


def test_karin_barely_ages_in_the_main_belt(durda, shared_data):
    for f in ("test_flora_ib.data", "test_flora_phys_par.dat", "test_flora_yarko_dadt_EDITED.out"):
        shared_data(f"boulder/{f}")                        # examples/main_belt_4gyr.toml reads these
    fam = scaled_family(durda["Basalt_5_30_1.8"], 0.3524)  # Karin's best fit
    aged = age_family(fam, 5.8 * u.Myr, REPO / "examples" / "main_belt_4gyr.toml", seeds=(1, 2))
    d = np.array([1.0, 2.5, 10.0]) * 1e3
    change = aged.change(d)
    assert np.all(change <= 0) and np.all(change > -0.02) and change[0] < 0
    assert aged.number(d, aged=False)[1] == pytest.approx(fam.curve.number(d[1]), rel=0.03)  # binned, read between edges


def test_an_old_family_loses_its_small_members(durda):
    old = age_family(scaled_family(durda["Basalt_5_30_1.8"], 0.35), 1.4 * u.Gyr, BACKGROUND, seeds=(1,))
    assert old.change(np.array([1e3]))[0] < -0.3
    members = old.members(1e3)
    assert members.size == pytest.approx(old.number(old.run.edges[old.run.edges <= 1e3][-1])[0], abs=0.5)
    assert np.all(np.diff(members) <= 0) and members[-1] >= old.run.edges[old.run.edges <= 1e3][-1]


def test_inversion_with_ageing_recovers_an_injected_parent_body(durda):
    age = 1.0 * u.Gyr
    true, name = 50e3, "Basalt_5_45_1.8"
    observed = age_family(scaled_family(durda[name], true / 100e3), age, BACKGROUND, seeds=(8,)).members(1e3)
    runs = [name, "Basalt_4_30_1.8"]
    res = invert_aged(observed, durda, 3e3, age, BACKGROUND, d_pb=np.geomspace(35e3, 75e3, 5), runs=runs,
                      seeds=(1, 2, 3), refine=5, confidence=0.95)
    lo, hi = res.interval
    assert res.best_run == name
    assert lo <= true <= hi and lo <= res.d_pb <= hi
    assert hi / lo - 1 < 0.2
    assert res.to_dict()["inputs"]["seeds"] == [1, 2, 3]
    with pytest.raises(ValueError, match="at least 3 increasing"):
        invert_aged(observed, durda, 3e3, age, BACKGROUND, d_pb=[40e3, 50e3], runs=runs)
