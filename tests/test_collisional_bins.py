"""Grid, conversions, rebinning and the Boulder input loaders."""
import numpy as np
import pytest

from collisional import boulder
from collisional.bins import Grid, bin_counts_from_cumulative, sphere_diameter, sphere_mass
from collisional.populations import initial_from_bins, initial_power_law


def test_sphere_mass_and_diameter_invert():
    D = np.geomspace(1e-2, 1e6, 17)
    m = sphere_mass(D, 3000.0)
    assert np.allclose(sphere_diameter(m, 3000.0), D, rtol=1e-14)
    assert sphere_mass(1.0, 6 / np.pi) == pytest.approx(1.0, rel=1e-15)


def test_grid_edges_are_geometric_midpoints():
    g = Grid.logarithmic(1.0, mass_ratio=1.5, n_bins=10)
    assert g.mass_ratio == pytest.approx(1.5, rel=1e-12)
    e = g.edges
    assert np.allclose(e[1:-1], np.sqrt(g.centers[1:] * g.centers[:-1]), rtol=1e-14)
    assert np.allclose(g.mass_edges(2500.0)[1:] / g.mass_edges(2500.0)[:-1], 1.5, rtol=1e-12)
    assert list(g.index_of_diameter([0.5 * e[0], g.centers[3], 2 * e[-1]])) == [-1, 3, 10]


def test_grid_rejects_bad_input():
    with pytest.raises(ValueError, match="mass_ratio"):
        Grid.logarithmic(1.0, 10.0, mass_ratio=1.0)
    with pytest.raises(ValueError, match="logarithmically"):
        Grid(np.array([1.0, 2.0, 5.0, 6.0]))


def test_power_law_rebinning_reproduces_the_cumulative_at_edges():
    g = Grid.logarithmic(1.0, mass_ratio=2.0, n_bins=40)
    n, m = initial_power_law(g, 2500.0, slope=-2.5, number_at=1e12, diameter_at=1.0)
    cum = np.cumsum(n[::-1])[::-1]
    expect = 1e12 * g.edges[:-1] ** -2.5
    big = expect >= 1e4
    assert np.allclose(cum[big], expect[big], rtol=1e-12)
    assert np.all(n[~big] == np.round(n[~big]))          # whole bodies where few
    assert np.allclose(m, n * sphere_mass(g.centers, 2500.0))
    # through a table of the cumulative: same counts
    n2 = bin_counts_from_cumulative(g, g.edges[:-1], np.maximum(cum, 1e-300))
    assert np.allclose(n2[big], n[big], rtol=1e-9)


def test_boulder_ib_and_sfd_files_agree(shared_data):
    ib = boulder.read_ib(shared_data("boulder/test_flora_ib.data"))
    sfd1 = boulder.read_sfd_edited(shared_data("boulder/test_flora_sfd1.dat_EDITED"))
    assert len(ib) == 2 and len(ib[0].body_mass) == 112
    assert np.allclose(ib[0].number, sfd1.number)
    assert ib[0].density == pytest.approx(3000.0, rel=1e-9)
    assert ib[1].density == pytest.approx(3040.0, rel=1e-9)
    assert ib[0].mass_ratio == pytest.approx(1.5, rel=1e-9)
    assert 2 * ib[0].radius[0] == pytest.approx(0.987654, rel=1e-6)   # 49.3827 cm radius
    g = Grid(ib[0].diameter)
    n, m = initial_from_bins(g, 3000.0, ib[0].diameter, ib[0].number, ib[0].bin_mass)
    assert np.array_equal(n, ib[0].number) and np.allclose(m, ib[0].bin_mass)


def test_boulder_small_files(shared_data):
    c = boulder.read_collprob(shared_data("boulder/test_flora_collprob.dat"))
    year = 365.25 * 86400
    assert c.p_i[0, 0] * 1e6 * year == pytest.approx(2.86e-18, rel=1e-12)
    assert c.v_imp[1, 1] == pytest.approx(4230.0)
    assert c.p_i[1, 0] * 1e6 * year == pytest.approx(2.73e-18, rel=1e-12)
    pp = boulder.read_phys_par(shared_data("boulder/test_flora_phys_par.dat"))
    assert [p.density for p in pp] == [3000.0, 3040.0]
    assert pp[0].qstar.a == -0.53 and pp[0].qstar.b == 1.36
    par = boulder.read_param(shared_data("boulder/test_flora_param.dat"))
    assert par.t_end / year == pytest.approx(1.4e9) and par.dt_max / year == pytest.approx(1e7)
    table = shared_data("boulder/test_flora_yarko_dadt_EDITED.out")
    tau = boulder.read_decay_table(table)
    assert tau(1e3) / (1e6 * year) == pytest.approx(4000.0)
    # log tau linear in log D: the Boulder code's read_yarko_tau + loginterp (6162461, yarko_decay.f)
    # at D = 3, 7, 30, 50, 300 m, 3, 7, 300 km print these tau [Myr]
    D = np.array([0.003, 0.007, 0.03, 0.05, 0.3, 3.0, 7.0, 300.0]) * 1e3
    ref = [1000.0, 714.285714, 968.781023, 1317.62516, 2783.926756, 4067.301881, 5423.539082, 311541.116786]
    assert tau(D) / (1e6 * year) == pytest.approx(ref, rel=1e-8)
    lin = boulder.read_decay_table(table, "linear")          # its linterp before that commit
    assert lin(3e3) / (1e6 * year) == pytest.approx(4000 + 0.5 * (4098.98 - 4000))
    assert lin(0.05e3) / (1e6 * year) == pytest.approx(500 + 1500 * 0.04 / 0.09)   # 13 % below log's
    with pytest.raises(ValueError, match="covers D"):
        tau(2e6)
    assert tau(2e6, extrapolate=True) == tau(1e6)
    names = boulder.read_yarko_list(shared_data("boulder/test_flora_yarko.dat"))
    assert [n.name for n in names] == ["yarko_dadt_EDITED.out"] * 2
    pd = boulder.read_pop_decay(shared_data("boulder/test_flora_pop_decay.dat"))
    assert pd.fraction_removed(0, 0.0, 1e9 * year) == 0.0
    assert not boulder.read_transport(shared_data("boulder/test_flora_transport.dat"), 2).any()
    bi = boulder.read_boulder_in(shared_data("boulder/test_flora_boulder.in"))
    assert bi.mass_ratio == 1.5 and bi.family_d_pb_min == pytest.approx(1e5)


def test_boulder_output_reader(tmp_path):
    """ob.data: per output time and population a header then (m [g], r [cm], M_bin [g]) rows;
    N(>=D) with the lower edges at geometric means of the output's own diameters."""
    from collisional.boulder import read_ob
    r = 50.0 * 1.5 ** (np.arange(6) / 3)          # cm, mass ratio 1.5
    m = 3.0 * 4 / 3 * np.pi * r**3                # g
    rows = []
    for t, scale in ((0.0, 1.0), (1e7, 0.5)):
        for pop, nb in ((1, 6), (2, 4)):
            rows.append(f"{t:.6e} {pop} {nb}")
            rows += [f"{m[k]:.10e} {r[k]:.10e} {m[k] * scale * 10.0 ** (5 - k):.10e}" for k in range(nb)]
    (tmp_path / "ob.data").write_text("\n".join(rows) + "\n")
    ob = read_ob(tmp_path / "ob.data")
    assert np.array_equal(ob.times, [0.0, 1e7]) and len(ob.bins[1]) == 2 and ob.bins[1][1].body_mass.size == 4
    n = 10.0 ** (5 - np.arange(6))
    D = 2 * r * 1e-2
    lower = np.sqrt(D[1:] * D[:-1])               # lower edges of bins 1..5 [m]
    assert ob.cumulative_at(0, 0.0, lower[2]) == pytest.approx(n[3:].sum(), rel=1e-9)
    assert ob.cumulative_at(0, 9e6, lower[2]) == pytest.approx(0.5 * n[3:].sum(), rel=1e-9)
    assert ob.cumulative_at(1, 0.0, 1e-3)[0] == pytest.approx(n[:4].sum(), rel=1e-9)   # below the grid: all
    (tmp_path / "bad.data").write_text("0.0 1 3\n1 2 3\n")
    with pytest.raises(ValueError, match="has 1 of 3 bins"):
        read_ob(tmp_path / "bad.data")


def test_example_decay_tables_interpolate_like_the_boulder_code(shared_data):
    """examples/main_belt_flora.toml reads the Boulder decay tables with log-log interpolation
    (the Boulder code's yarko_decay.f at 6162461); "linear" picks its older linterp."""
    import tomllib
    from pathlib import Path
    from collisional.config import load_config
    root = str(shared_data("boulder/test_flora_yarko_dadt_EDITED.out").parents[1])
    example = Path(__file__).resolve().parents[1] / "examples" / "main_belt_flora.toml"
    raw = tomllib.loads(example.read_text().replace("../../shared/data", root))   # where the fixture found them
    raw["run"]["output"] = ""
    assert {p.decay.interpolation for p in load_config(raw, base_dir=example.parent).spec.populations} == {"log"}
    raw["population"][0]["decay"]["interpolation"] = "linear"
    assert load_config(raw, base_dir=example.parent).spec.populations[0].decay.interpolation == "linear"
    raw["population"][0]["decay"]["interpolation"] = "cubic"
    with pytest.raises(ValueError, match=r"decay\.interpolation must be one of \('log', 'linear'\)"):
        load_config(raw, base_dir=example.parent)
