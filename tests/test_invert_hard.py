"""The inversion on hard cases (issue 12, item 9): a family with few members above completeness
(<= 5) and one whose largest member lies above every library run. The interval widens to one
that holds the true D_pb where the bootstrap alone does not, and a warning says why."""
import numpy as np
import pytest

from breakups.cli import main
from collisional import invert
from collisional.family import relation_family, scaled_family
from collisional.family_data import load_sfd_library
from collisional.inverse import FEW_MEMBERS


@pytest.fixture(scope="module")
def durda(shared_data):
    return load_sfd_library(shared_data("durda2007_sfd"))


def _three_members(durda):
    """The first family of ``bench_stability.py invert-hard``: Basalt_3_45_1.4 scaled by f = 0.268
    (D_pb = 26.8 km), completeness where the model expects 4 members; 3 drawn above it."""
    rng = np.random.default_rng(11)
    fam = scaled_family(durda["Basalt_3_45_1.4"], 10 ** rng.uniform(-0.7, 0.3))
    c = float(10 ** np.interp(np.log10(4.0), np.log10(fam.sfd.number), np.log10(fam.sfd.diameter)))
    return fam, fam.sample(rng, c), c


@pytest.mark.parametrize("method", ["scaling", "poisson"])
def test_few_members_widen_the_interval_to_the_profile_and_warn(durda, method):
    fam, members, c = _three_members(durda)
    assert np.sum(members >= c) == 3 and fam.d_pb == pytest.approx(26.83e3, rel=1e-3)
    res = invert(members, durda, c, method=method, n_bootstrap=60, seed=0)
    (blo, bhi), (lo, hi) = res.bootstrap_interval, res.interval
    # the bootstrap over three bodies misses the true D_pb (measured [22.39, 26.55] km for scaling,
    # [23.01, 26.58] km for poisson) ...
    assert not blo <= fam.d_pb <= bhi
    # ... the reported interval is its envelope with the profile one and holds it
    # (measured [22.39, 27.11] and [21.20, 29.36] km)
    assert lo <= blo and hi > bhi and lo <= fam.d_pb <= hi
    assert res.interval_method == "bootstrap+profile"
    assert len(res.warnings) == 1 and f"only 3 members above the completeness limit (<= {FEW_MEMBERS})" in res.warnings[0]
    assert f"widened to [{lo / 1e3:.4g}, {hi / 1e3:.4g}] km" in res.warnings[0]
    if method == "poisson":  # the envelope with the profile-likelihood interval
        assert (lo, hi) == (min(blo, res.profile_interval[0]), max(bhi, res.profile_interval[1]))
    else:  # where the misfit minimised over runs first rises by chi^2_1(0.68) = 0.989 above the best
        grid, profile = res.profile_d_pb, res.profile_misfit
        j = np.argmin(profile) + np.flatnonzero(profile[np.argmin(profile):] > profile.min() + 0.989)[0]
        assert grid[j - 1] <= hi <= grid[j]
    assert "warning: only 3 members" in res.summary()
    assert res.to_dict()["warnings"] == list(res.warnings)


def test_many_members_keep_the_bootstrap_interval(durda):
    fam = scaled_family(durda["Basalt_5_45_1.8"], 0.5)
    c = 1.2 * fam.curve.resolved_min
    members = fam.sample(np.random.default_rng(3), c)
    assert members.size == 23
    res = invert(members, durda, c, n_bootstrap=60, seed=1)
    assert res.warnings == () and res.interval == res.bootstrap_interval and res.interval_method == "bootstrap"


def test_poisson_with_three_members_widens_a_degenerate_bootstrap(durda):
    """Three members: every bootstrap replicate picks the same D_pb (a zero-width interval)."""
    fam = scaled_family(durda["Basalt_3_75_2.6"], 0.5)
    c = 1.2 * fam.curve.resolved_min
    members = fam.sample(np.random.default_rng(5), c)
    assert np.sum(members >= c) == 3
    res = invert(members, durda, c, method="poisson", n_bootstrap=60)
    blo, bhi = res.bootstrap_interval
    lo, hi = res.interval
    assert bhi / blo - 1 < 1e-9                 # measured [51.79, 51.79] km
    assert hi / lo - 1 > 0.03                   # measured [51.79, 53.79] km, the profile interval
    assert (lo, hi) == pytest.approx(res.profile_interval, rel=1e-12)
    assert "only 3 members" in res.warnings[0]


def test_largest_member_above_every_run_widens_to_the_library_reach(durda):
    """A cratering family (Q_eff/Q*_D = 0.1: the largest remnant holds 92 % of D_pb = 40 km)
    against the runs whose largest remnant holds < 50 % of the target: no run makes it."""
    fam = relation_family("sevecek2017", 40e3, 5e3, phi=45.0, x=0.1)
    members = fam.sample(np.random.default_rng(2), 1e3)
    small = durda.select([r.name for r in durda if (r.sfd.diameter[0] / r.d_target) ** 3 < 0.5])
    lr_max = max((r.sfd.diameter[0] / r.d_target) ** 3 for r in small)
    assert len(small) == 52 and lr_max == pytest.approx(0.494, abs=1e-3)
    for method in ("scaling", "poisson"):
        res = invert(members, small, 1e3, method=method, n_bootstrap=40)
        blo, bhi = res.bootstrap_interval
        lo, hi = res.interval
        assert not blo <= 40e3 <= bhi           # measured [35.35, 36.87] and [38.34, 39.16] km
        assert lo <= 40e3 <= hi
        assert lo == pytest.approx(res.d_pb_range[0], rel=1e-12)
        assert lo == pytest.approx(0.9 * res.mass_diameter, rel=1e-12)
        assert hi == pytest.approx(members.max() / lr_max ** (1 / 3), rel=1e-9)   # 49.2 km
        assert res.interval_method.endswith("+largest-member")
        assert any("more than any library run's largest remnant" in w and "49.4 %" in w for w in res.warnings)
    # with every run (largest remnants up to the whole target) there is nothing to warn about
    full = invert(members, durda, 1e3, n_bootstrap=40)
    assert full.warnings == () and full.bootstrap_interval[0] <= 40e3 <= full.bootstrap_interval[1]


def test_cli_prints_the_warning(tmp_path, capsys):
    """Four members against the sevecek2017 relation: the CLI prints the widening and its reason."""
    sfd = tmp_path / "four.sfd"
    sfd.write_text("30 1\n12 2\n10 3\n9 4\n")
    assert main(["invert", str(sfd), "--library", "sevecek2017", "--completeness", "8", "--plot", "",
                 "--bootstrap", "40", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "warning: only 4 members above the completeness limit (<= 5)" in out
