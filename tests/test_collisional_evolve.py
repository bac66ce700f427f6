"""The time loop: mass conservation per step with booked losses, reproducibility and scatter
by seed, dynamical decay, adaptive steps, the TOML/dict config, HDF5 output and the CLI."""
import numpy as np
import pytest

import collisional
from collisional.config import load_config
from collisional.evolution import YEAR, Engine


def small_config(**over):
    cfg = {
        "run": {"t_end": "200 Myr", "output_every": "50 Myr", "seeds": [1], "output": ""},
        "grid": {"d_min": "1 m", "d_max": "30 km", "mass_ratio": 2.0},
        "numerics": {"dt_max": "10 Myr"},
        "fragments": {"relation": "morbidelli2009"},
        "population": [{"name": "belt", "density": 2500, "qstar": "benz_asphaug_1999",
                        "initial": {"power_law": {"slope": -2.3, "number_at": 1e10, "diameter_at": "1 m",
                                                  "d_max": "25 km"}}}],
    }
    for k, v in over.items():
        cfg.setdefault(k, {}).update(v) if isinstance(v, dict) else cfg.__setitem__(k, v)
    return cfg


def test_mass_is_conserved_per_step_up_to_booked_flows():
    run = collisional.evolve(small_config(), progress=False)
    st = run.stats[1]
    assert st["steps"] > 20
    assert st["worst_step_mass_error"] < 1e-12            # every step, flows booked
    M = run.mass[1].sum(axis=(1, 2))
    b = run.mass_flows(1)
    change = b["from_tail"] - b["below_grid"] - b["decayed"] - b["roundoff"]
    assert np.allclose(M - M[0], change.sum(axis=1), rtol=0, atol=1e-11 * M[0])
    assert b["below_grid"][-1].sum() > 0 and b["from_tail"][-1].sum() > 0   # both flows are real


def test_same_seed_same_run_different_seeds_scatter():
    cfg = small_config(run={"seeds": [1, 2, 3]})
    a = collisional.evolve(cfg, progress=False)
    b = collisional.evolve(small_config(run={"seeds": [1]}), progress=False)
    assert np.array_equal(a.number[1], b.number[1]) and np.array_equal(a.mass[1], b.mass[1])
    assert not np.array_equal(a.number[1][-1], a.number[2][-1])
    sc = a.scatter("belt", "final", [1e3, 1e4])
    assert sc["values"].shape == (3, 2) and np.all(sc["std"] > 0)
    assert np.allclose(sc["mean"], sc["values"].mean(axis=0))


def test_poisson_rounding_runs_and_differs():
    a = collisional.evolve(small_config(numerics={"rounding": "poisson"}), progress=False)
    b = collisional.evolve(small_config(), progress=False)
    assert a.stats[1]["worst_step_mass_error"] < 1e-12
    assert not np.array_equal(a.number[1][-1], b.number[1][-1])


def test_dynamical_decay_matches_exponential():
    """Collisions off (p_i = 0): N(t) = N0 exp(-t/tau) with stochastic rounding."""
    cfg = small_config(collisions={"p_i": 0.0}, run={"t_end": "1 Gyr", "output_every": "250 Myr"})
    import tempfile, pathlib
    with tempfile.TemporaryDirectory() as d:
        tab = pathlib.Path(d) / "tau.out"
        tab.write_text("0 500.\n1000000 500.\n")      # tau = 500 Myr at every size
        cfg["population"][0]["decay"] = {"table": str(tab)}
        run = collisional.evolve(cfg, progress=False)
    N0 = run.number[1][0, 0]
    t = run.times_yr
    N = run.number[1][:, 0].sum(axis=1)
    expect = N0.sum() * np.exp(-t / 5e8)
    assert np.allclose(N, expect, rtol=1e-3)                      # 1e10 bodies: tiny noise
    assert run.mass_flows(1)["decayed"][-1, 0] == pytest.approx(run.mass[1][0].sum() - run.mass[1][-1].sum(),
                                                                   rel=1e-12)


def test_adaptive_step_redoes_steps_that_lose_too_much():
    """A first step of 100 Myr is far too long: it is redone with smaller steps until no bin
    (with enough expected events to judge) loses more than max_loss_fraction."""
    num = {"dt_initial": "100 Myr", "dt_max": "100 Myr", "max_courant": 1.0}
    busy = {"p_i": "3e-15 km-2 yr-1"}           # a collisional belt: lifetimes << 100 Myr at small D
    loose = collisional.evolve(small_config(numerics=dict(num, max_loss_fraction=0.9), collisions=busy), progress=False)
    tight = collisional.evolve(small_config(numerics=dict(num, max_loss_fraction=0.05), collisions=busy), progress=False)
    assert tight.stats[1]["rejected_steps"] > 0
    assert tight.stats[1]["worst_accepted_loss"] <= 0.05 < loose.stats[1]["worst_accepted_loss"]
    assert tight.stats[1]["steps"] > loose.stats[1]["steps"]


def test_hdf5_round_trip_and_sfd(tmp_path):
    out = tmp_path / "run.h5"
    run = collisional.evolve(small_config(run={"seeds": [4, 5], "output": str(out)}), progress=False)
    back = collisional.read_run(out)
    assert back.seeds == [4, 5] and back.fingerprint == run.fingerprint
    d, N = back.sfd("belt", 200e6 * YEAR)
    d2, N2 = run.sfd("belt", "final")
    assert np.array_equal(d, d2) and np.array_equal(N, N2)
    assert np.all(np.diff(d) > 0) and np.all(np.diff(N) <= 0)       # cumulative N(>=D)
    assert N[0] == pytest.approx(run.number[4][-1, 0].sum(), rel=1e-14)   # cumsum vs sum: rounding order
    assert back.config["population"][0]["name"] == "belt" and back.code_version
    with pytest.raises(ValueError, match="no output near"):
        back.sfd("belt", 5e9 * YEAR)
    with pytest.raises(ValueError, match="unknown population"):
        back.sfd("flora", "final")
    # resume: the finished seeds are read back, not recomputed
    again = collisional.evolve(small_config(run={"seeds": [4, 5, 6], "output": str(out)}), progress=False)
    assert np.array_equal(again.number[4], run.number[4]) and 6 in collisional.read_run(out).seeds
    with pytest.raises(ValueError, match="different inputs"):
        collisional.evolve(small_config(run={"seeds": [4], "output": str(out), "t_end": "100 Myr"}), progress=False)


def test_breakups_are_listed():
    # ten times the default p_i: about 6 catastrophic breakups of >= 1 km targets expected
    cfg = small_config(breakups={"d_min": "1 km", "max_lr_fraction": 0.5}, collisions={"p_i": "2.86e-17 km-2 yr-1"})
    run = collisional.evolve(cfg, progress=False)
    b = run.breakups(1)
    assert b.size > 0
    assert np.all(b["D_target"] >= 1e3) and np.all(b["M_lr_over_M_tot"] <= 0.5)
    assert np.all(b["Q_over_QD"] > 0.5) and np.all(b["D_projectile"] <= b["D_target"] * 1.3)
    assert np.all((b["time"] > 0) & (b["time"] <= 200e6 * YEAR))


@pytest.mark.parametrize("section, key, value, match", [
    ("run", "t_end", "-1 Gyr", "t_end"),
    ("numerics", "max_loss_fraction", 1.5, "max_loss_fraction"),
    ("numerics", "rounding", "nearest", "rounding"),
    ("fragments", "relation", "nope", "unknown relation"),
    ("grid", "mass_ratio", 0.5, "mass_ratio"),
    ("run", "bogus", 1, "unknown key"),
])
def test_config_errors_name_the_parameter(section, key, value, match):
    cfg = small_config(**{section: {key: value}})
    with pytest.raises(ValueError, match=match):
        load_config(cfg)


def test_cli_evolve(tmp_path, capsys):
    from breakups.cli import main
    toml = tmp_path / "c.toml"
    toml.write_text('''
[run]
t_end = "50 Myr"
output_every = "25 Myr"
output = "c.h5"
seeds = [1, 2]
[grid]
d_min = "1 m"
d_max = "10 km"
mass_ratio = 2.0
[fragments]
relation = "sevecek2017"
[[population]]
name = "belt"
density = 2700
qstar = "benz_asphaug_1999"
initial = { power_law = { slope = -2.4, number_at = 1e9, diameter_at = "1 m", d_max = "8 km" } }
[plot]
times = ["0 yr", "50 Myr"]
''')
    assert main(["evolve", str(toml), "--no-progress", "--plot", str(tmp_path / "p.jpg")]) == 2  # before the run
    assert "'.jpg'" in capsys.readouterr().err and not (tmp_path / "c.h5").exists()
    assert main(["evolve", str(toml), "--no-progress", "--plot", str(tmp_path / "p.png")]) == 0
    out = capsys.readouterr().out
    assert "N(>=1 km)" in out and "+/-" in out and (tmp_path / "c.h5").is_file() and (tmp_path / "p.png").is_file()
    assert main(["evolve", str(tmp_path / "missing.toml")]) == 2


def test_model_spec_api_for_other_packages():
    """evolve() takes a ModelSpec built in Python (how a synthetic family can be aged)."""
    cfg = load_config(small_config())
    run = collisional.evolve(cfg.spec, progress=False)
    assert run.seeds == [1] and run.number[1].shape[1:] == (1, cfg.spec.grid.n)
    e = Engine(cfg.spec)
    assert np.array_equal(e.run(1).number, run.number[1])


@pytest.mark.parametrize("relation", ["sevecek2017", "morbidelli2009"])
def test_tabulated_relations_match_exact_evaluation(relation):
    """The relation tables (64 points per decade in x) agree with calling the relation."""
    cfg = load_config(small_config(fragments={"relation": relation}))
    e = Engine(cfg.spec)
    tab = e.outcomes()
    cfg.spec.tabulate_relation = False
    exact = Engine(cfg.spec).outcomes()
    assert tab.tp.size == exact.tp.size > 100
    d_lr = np.abs(tab.flr - exact.flr)
    assert np.max(d_lr) < 1e-4                        # absolute
    ej_t, ej_e = 1 - tab.flr, 1 - exact.flr
    smooth = ej_e > 1e-9
    assert np.median(np.abs(ej_t[smooth] / ej_e[smooth] - 1)) < 1e-3   # the ejected mass, relative
    lf = exact.flf > 1e-6                             # where the largest fragment matters
    assert np.max(np.abs(tab.flf[lf] / exact.flf[lf] - 1)) < 1e-2
    assert np.max(np.abs(tab.q - exact.q)) < 1e-2


def test_sampled_relation_coefficients_differ_by_seed():
    cfg = load_config(small_config(fragments={"relation": "sevecek2017", "sample_coefficients": True}))
    e = Engine(cfg.spec)
    e.run(1)
    c1 = e.fragmentation.relation.coefficients
    e.run(2)
    c2 = e.fragmentation.relation.coefficients
    e.run(1)
    assert c1 != c2 and e.fragmentation.relation.coefficients == c1


def test_fingerprint_is_stable_for_relation_objects():
    import fits
    a = load_config(small_config(fragments={"relation": fits.relations.get("morbidelli2009")}))
    b = load_config(small_config(fragments={"relation": fits.relations.get("morbidelli2009")}))
    c = load_config(small_config(fragments={"relation": fits.relations.get("sevecek2017")}))
    assert a.fingerprint == b.fingerprint != c.fingerprint


def test_jobs_give_the_same_run_as_one_process(tmp_path):
    """Seeds in worker processes (jobs=2) give the same SFDs, budgets and breakups as one process."""
    cfg = small_config(run={"seeds": [1, 2, 3], "t_end": "100 Myr"})
    one = collisional.evolve(cfg, progress=False)
    out = tmp_path / "jobs.h5"
    two = collisional.evolve(cfg, progress=False, jobs=2, output=out)
    assert two.seeds == one.seeds == [1, 2, 3] and collisional.read_run(out).seeds == [1, 2, 3]
    for s in one.seeds:
        assert np.array_equal(one.number[s], two.number[s]) and np.array_equal(one.mass[s], two.mass[s])
        assert all(np.array_equal(one.budget[s][k], two.budget[s][k]) for k in one.budget[s])
        assert np.array_equal(one.breakups(s), two.breakups(s))
    with pytest.raises(ValueError, match="jobs"):
        collisional.evolve(cfg, progress=False, jobs=-1)


def test_rates_skip_empty_target_bins_and_list_the_pairs_drawn():
    """The rate pass skips target bins with less than one body block-wise and lists the pairs with a
    non-zero rate; the draw visits only those and lists the pairs with collisions: the same rates
    as P N_t N_p (D_t + D_p)^2 / 4 over all pairs, the same counts as rounding every pair."""
    from collisional.evolution import _draw_counts, _step_rates
    cfg = load_config(small_config(population=[
        {"name": "a", "density": 2500, "qstar": "benz_asphaug_1999",
         "initial": {"power_law": {"slope": -2.3, "number_at": 1e10, "diameter_at": "1 m", "d_max": "25 km"}}},
        {"name": "b", "density": 2000, "qstar": "benz_asphaug_1999",
         "initial": {"power_law": {"slope": -2.5, "number_at": 1e8, "diameter_at": "1 m", "d_max": "5 km"}}}]))
    e = Engine(cfg.spec)
    pt = e.outcomes()
    rng = np.random.default_rng(4)
    N = np.floor(10 ** rng.uniform(-0.5, 6, (e.npop, e.n)))
    N[:, rng.random(e.n) < 0.3] = 0.0                 # empty target bins, some in both populations
    N[0, 5], N[1, 7] = 1.0, 1.0                       # a single body: no pair within its bin
    Next = np.concatenate((e.tail_counts(N)[0], N), axis=1)
    m = pt.tp.size
    rate, phi, active = np.full(m, np.nan), np.full(m, np.nan), np.zeros(m, np.int64)
    acc = [np.zeros((e.npop, e.n)) for _ in range(3)]
    na = _step_rates(pt.blocks, pt.sig, pt.is_self, pt.tp, pt.pp, pt.K, pt.L, pt.G, pt.stays, pt.dlog, N, Next,
                     e.ln_mass_ratio, e.lnr, rate, phi, *acc, active)
    Nt, Np = N[pt.tp, pt.K], Next[pt.pp, pt.L]
    ref = np.where(pt.is_self, 0.5 * Nt * (Nt - 1.0), Nt * Np) * pt.sig
    ref[(Nt < 1) | (Np < 1)] = 0.0
    assert np.count_nonzero(Nt < 1) > m // 10 and np.all(np.isfinite(phi))
    assert np.array_equal(rate, ref) and np.array_equal(active[:na], np.flatnonzero(ref > 0))
    dt = 1e6 * YEAR
    u = rng.random(2 * m)
    counts, cross, realised = np.full(m, np.nan), np.full(m, np.nan), np.zeros(m, np.int64)
    nr = _draw_counts(active[:na], rate, phi, dt, u, counts, cross, realised)
    lam = ref * dt
    c_ref = np.floor(lam) + (u[0::2] < lam - np.floor(lam)) * (ref > 0)
    assert 0 < nr < na and np.array_equal(counts, c_ref) and np.array_equal(realised[:nr], np.flatnonzero(c_ref))
    x = c_ref * np.abs(phi)
    x_ref = np.minimum(np.floor(x) + (u[1::2] < x - np.floor(x)), c_ref) * (phi != 0)
    assert np.array_equal(cross, x_ref) and np.count_nonzero(cross) > 0
