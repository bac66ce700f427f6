"""Interlopers, the completeness limit from the SFD roll-over and the sensitivity of D_pb."""
import json
import math

import numpy as np
import pytest

from breakups.cli import main
from collisional.family import scaled_family
from collisional.family_data import ObservedMembers, load_observed_members, load_sfd_library
from collisional.interlopers import find_interlopers, top_outlier_p_values
from collisional.sensitivity import rollover_diameter, sensitivity

MEMBERS = "nesvorny2015_members_karin_veritas_datura_koronis.csv"
H_TABLE = "karin_members_H_astdys.csv"


@pytest.fixture(scope="module")
def durda(shared_data):
    return load_sfd_library(shared_data("durda2007_sfd"))


@pytest.fixture(scope="module")
def karin(shared_data):
    return load_observed_members(shared_data(MEMBERS), family="Karin", h_table=shared_data(H_TABLE), albedo=0.21)


@pytest.mark.parametrize("seed", range(8))
def test_two_injected_interlopers_are_found_and_nothing_else(durda, seed):
    rng = np.random.default_rng(seed)
    fam = scaled_family(durda["Basalt_5_30_1.8"], 0.35)   # Karin's best Durda run
    c = 1.2 * fam.curve.resolved_min
    d = fam.sample(rng, c)
    numbers = np.r_[832, rng.choice(np.arange(2000, 200000), d.size - 1, replace=False)]
    injected = np.array([1.09, 1.06]) * d[0]               # like (1079) and (1618) in Karin
    order = rng.permutation(d.size + 2)
    obs = ObservedMembers(np.r_[d, injected][order], np.r_[numbers, 1079, 1618][order], "synthetic")
    rep = find_interlopers(obs, c)
    assert sorted(x.number for x in rep.flagged) == [1079, 1618]
    assert all(x.rule == "larger than the largest remnant" for x in rep.flagged)
    assert rep.largest_remnant == (832, d[0])
    assert np.array_equal(np.sort(rep.kept.diameter), np.sort(d))
    assert rep.rules == {"larger than the largest remnant": "applied", "top outlier": "applied"}
    # the SFD alone (no numbers) does not tell them from a largest remnant and its fragments
    assert find_interlopers(obs.diameter, c).flagged == ()


def _pareto(rng, n, alpha, d_min):
    return np.sort(d_min * rng.uniform(size=n) ** (-1.0 / alpha))[::-1]


def test_top_outlier_p_values_are_uniform_for_a_power_law():
    rng = np.random.default_rng(3)
    p = np.array([top_outlier_p_values(_pareto(rng, 60, 3.0, 1e3), 3) for _ in range(3000)])
    for j in range(3):
        assert np.mean(p[:, j] < 0.05) == pytest.approx(0.05, abs=0.012)
        assert np.mean(p[:, j] < 0.2) == pytest.approx(0.2, abs=0.025)


def test_bodies_far_above_the_fragments_are_top_outliers():
    frags = 1e3 * ((np.arange(1, 61) - 0.5) / 60) ** (-1 / 3)   # expected order statistics, slope -3
    lr = 1000 * frags[0]
    one = find_interlopers(np.r_[lr, 200 * frags[0], frags], 1e3)
    assert [x.diameter for x in one.flagged] == [200 * frags[0]]
    assert one.flagged[0].rule == "top outlier" and one.flagged[0].number is None
    # two together (each masks the other in a one-at-a-time test) are flagged as a group
    two = find_interlopers(np.r_[lr, 40 * frags[0], 35 * frags[0], frags], 1e3)
    assert sorted(x.diameter for x in two.flagged) == [35 * frags[0], 40 * frags[0]]
    # a single body has to stand far clear of a power law of cumulative slope -3 to be flagged
    assert find_interlopers(np.r_[lr, 8 * frags[0], frags], 1e3).flagged == ()
    assert find_interlopers(np.r_[lr, 8 * frags[0], frags], 1e3, p_value=0.05).flagged[0].diameter == 8 * frags[0]
    assert find_interlopers(np.r_[lr, frags], 1e3).flagged == ()
    few = find_interlopers(np.r_[lr, frags[:8]], 1e3)
    assert few.flagged == () and few.rules["top outlier"].startswith("fewer than 12 fragments")


def test_karin_interlopers(karin):
    rep = find_interlopers(karin, 2.5e3)
    assert [x.number for x in rep.flagged] == [1079, 1618]
    assert rep.largest_remnant[0] == 832
    assert rep.largest_remnant[1] == pytest.approx(1329e3 / math.sqrt(0.21) * 10 ** (-11.18 / 5))
    assert rep.kept.diameter.size == karin.diameter.size - 2
    assert find_interlopers(karin, 2.5e3, largest_remnant=1079).flagged == ()
    assert "switched off" in find_interlopers(karin, 2.5e3, largest_remnant=None).rules[
        "larger than the largest remnant"]
    with pytest.raises(ValueError, match=r"largest_remnant \(5\) is not a member"):
        find_interlopers(karin, 2.5e3, largest_remnant=5)


def test_rollover_is_the_upper_edge_of_the_fullest_bin():
    rng = np.random.default_rng(0)
    counts = [5, 40, 90, 60, 30, 12, 4]                    # bins of 0.1 dex from log10 D = 3.0
    d = np.concatenate([10 ** (3.0 + 0.1 * (k + rng.uniform(size=n))) for k, n in enumerate(counts)])
    assert rollover_diameter(d) == pytest.approx(10 ** 3.3)
    with pytest.raises(ValueError, match="at least 10 members"):
        rollover_diameter(d[:5])


def test_karin_rollover(karin):
    assert rollover_diameter(karin.diameter) == pytest.approx(10 ** 3.2)   # 1.58 km at p_V = 0.21


def test_albedo_rescales_d_pb_with_the_completeness_fixed_in_h(karin, durda):
    # scaled runs are scale-free: D_pb goes exactly as p_V^-1/2 (relation libraries only nearly: Q*_D(D))
    rows = sensitivity(karin, 0.21, 2.5e3, [durda], albedos=(0.15, 0.30), method="poisson", n_bootstrap=0,
                       runs=["Basalt_5_30_1.8", "Basalt_3_30_1.4", "Basalt_5_45_1.4"])
    assert len(rows) == 4 and [r.interlopers_removed for r in rows] == [True, False, True, False]
    a, b = rows[0], rows[2]
    assert b.completeness / a.completeness == pytest.approx(math.sqrt(0.15 / 0.30))
    assert a.d_pb / b.d_pb == pytest.approx(math.sqrt(0.30 / 0.15), rel=1e-4)
    assert a.members == b.members == rows[1].members - 2


def test_invert_karin_reports_interlopers_and_both_results(shared_data, tmp_path, capsys):
    js = tmp_path / "karin.json"
    args = ["invert", str(shared_data(MEMBERS)), "--family", "Karin", "--h-table", str(shared_data(H_TABLE)),
            "--albedo", "0.21", "--library", f"{shared_data('durda2007_sfd')},morbidelli2009",
            "--completeness", "2.5", "--bootstrap", "20", "--plot", "", "--top", "2"]
    assert main(args + ["--json", str(js)]) == 0
    out = capsys.readouterr().out
    assert "(1079) D = 18.4 km: larger than the largest remnant" in out and "(1618)" in out
    assert "with the interlopers removed:" in out and "79 members above it, largest 16.8428 km" in out
    assert "D_pb by library (interlopers removed | every member):" in out and "relation morbidelli2009:" in out
    data = json.loads(js.read_text())
    assert [x["number"] for x in data["interlopers"]["flagged"]] == [1079, 1618]
    assert data["observed_members_above_completeness"] == 79
    assert data["with_every_member"]["observed_members_above_completeness"] == 81
    assert data["with_every_member"]["d_pb_m"] > data["d_pb_m"]
    assert len(data["libraries"]) == 2 and data["inputs"]["version"]
    assert main(args + ["--no-interlopers"]) == 0
    out = capsys.readouterr().out
    assert "interloper rules switched off" in out and "81 members above it, largest 18.383 km" in out


def test_invert_completeness_auto(shared_data, capsys):
    args = ["invert", str(shared_data(MEMBERS)), "--family", "Karin", "--h-table", str(shared_data(H_TABLE)),
            "--albedo", "0.21", "--library", "sevecek2017", "--bootstrap", "0", "--method", "poisson",
            "--plot", "", "--top", "1"]
    assert main(args) == 0
    assert "completeness limit 1.58 km: where the observed differential SFD rolls over" in capsys.readouterr().out
    assert main(["invert", str(shared_data("boulder/test_flora_8_Flora_family.dat_hc")), "--library",
                 "sevecek2017", "--plot", ""]) == 2
    assert "--completeness auto needs a list of members" in capsys.readouterr().err
