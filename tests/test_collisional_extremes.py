"""The collisional model on extreme inputs (issue 12, item 8): SFDs far steeper and shallower
than Dohnanyi's, empty bins, one body larger than every projectile, P_i = 1e-16 km^-2 yr^-1,
Poisson rounding at expected counts <= 1e-6. In each the mass budget closes to 1e-12 every step,
nothing goes negative or NaN, and each bad config gets a one-line error naming the parameter, its
allowed range and the TOML file.

``CASES`` and :func:`figures` also drive ``benchmarks/bench_stability.py collisional`` (the
figures in docs/performance.md, "Numerical stability on hard cases")."""
import re

import numpy as np
import pytest

import collisional
from collisional.bins import Grid
from collisional.config import load_config
from collisional.evolution import YEAR, Engine, _step_rates

GRID = {"d_min": "1 m", "d_max": "30 km", "mass_ratio": 2.0}     # 46 bins


def _config(initial, *, grid=GRID, t_end="500 Myr", collisions=None, numerics=None, population=None, **extra):
    cfg = {"run": {"t_end": t_end, "output_every": "100 Myr", "seeds": [1], "output": ""},
           "grid": dict(grid), "numerics": {"dt_max": "10 Myr", **(numerics or {})},
           "fragments": {"relation": "morbidelli2009"},
           "collisions": {"p_i": "2.86e-18 km-2 yr-1", "v_imp": 5.77, **(collisions or {})},
           "population": [{"name": "belt", "density": 2500, "qstar": "benz_asphaug_1999", "initial": initial}]
           + (population or []), **extra}
    return cfg


def _power_law(slope, number_at, d_max="25 km"):
    return {"power_law": {"slope": slope, "number_at": number_at, "diameter_at": "1 m", "d_max": d_max}}


def _centres(grid):
    return Grid.logarithmic(1.0, mass_ratio=grid["mass_ratio"], d_max=float(grid["d_max"].split()[0]) * 1e3).centers


def _gappy():
    """Dohnanyi counts in every fourth bin only, and nothing at all from 30 m to 1 km."""
    D = _centres(GRID)
    n = np.floor(1e10 * D ** -2.5 * (1 - 2 ** (-2.5 / 3)))
    n[(np.arange(D.size) % 4 != 0) | ((D > 30) & (D < 1e3)) | (D > 25e3)] = 0.0
    return {"number": [float(v) for v in n]}


BIG = {"d_min": "1 m", "d_max": "1000 km", "mass_ratio": 2.0}


def _lone_giant():
    """A swarm up to 1 km (cumulative slope -2.5) and one 500 km body, alone in the top decades."""
    D = _centres(BIG)
    n = np.floor(1e10 * D ** -2.5 * (1 - 2 ** (-2.5 / 3)))
    n[D > 1e3] = 0.0
    n[int(np.argmin(np.abs(D - 500e3)))] = 1.0
    return {"number": [float(v) for v in n]}


#: name -> config (500 Myr, one seed)
CASES = {
    "dohnanyi (reference)": _config(_power_law(-2.5, 1e10)),
    "steep, slope -4.5": _config(_power_law(-4.5, 1e14)),
    "shallow, slope -1.0": _config(_power_law(-1.0, 1e5)),
    "empty bins": _config(_gappy(), population=[{"name": "empty", "density": 2000, "qstar": "benz_asphaug_1999",
                                                 "initial": {"number": [0.0] * 46}}]),
    "lone 500 km body": _config(_lone_giant(), grid=BIG),
    "P_i = 1e-16 km-2 yr-1": _config(_power_law(-2.5, 1e10), collisions={"p_i": "1e-16 km-2 yr-1"}),
    "P_i = 1e-16, first step 10 Myr": _config(_power_law(-2.5, 1e10), collisions={"p_i": "1e-16 km-2 yr-1"},
                                              numerics={"dt_initial": "10 Myr"}),
    "P_i = 1e-16, Poisson": _config(_power_law(-2.5, 1e10), collisions={"p_i": "1e-16 km-2 yr-1"},
                                    numerics={"rounding": "poisson"}),
    "Poisson, counts <= 1e-6": _config(_power_law(-2.5, 1e10), collisions={"p_i": "1e-31 km-2 yr-1"},
                                       numerics={"rounding": "poisson"},
                                       breakups={"d_min": "1 m", "max_lr_fraction": 1.0}),
}


def figures(run, spec):
    """The invariants of one seed's run, asserted, and its figures (worst step mass error,
    budget closure, smallest non-zero count, steps)."""
    st = run.stats[1]
    N, M = run.number[1], run.mass[1]
    assert np.all(np.isfinite(N)) and np.all(np.isfinite(M))
    assert np.all(N >= 0) and np.all(M >= 0) and np.array_equal(N > 0, M > 0)
    few = N[1:] < spec.integer_below           # whole bodies below 1e4 after the first step (the initial
    assert np.array_equal(N[1:][few], np.round(N[1:][few]))   # SFD is whole where its cumulative is < 1e4)
    # every occupied bin's mean body stays inside its bin (the top bin may grow past its upper edge)
    me = np.stack([spec.grid.mass_edges(p.density) for p in spec.populations])
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = M / N
    occ = N > 0
    lo = np.broadcast_to(me[:, :-1], N.shape)
    hi = np.broadcast_to(me[:, 1:], N.shape).copy()
    hi[..., -1] = np.inf
    assert np.all(mean[occ] >= lo[occ] * (1 - 1e-9)) and np.all(mean[occ] < hi[occ] * (1 + 1e-9))
    assert st["worst_step_mass_error"] < 1e-12
    b = run.mass_flows(1)
    total = M.sum(axis=2)
    change = b["from_tail"] - b["below_grid"] - b["decayed"] - b["roundoff"]
    closure = float(np.abs(total.sum(axis=1) - total[0].sum() - change.sum(axis=1)).max() / total[0].sum())
    assert closure < 1e-12
    return dict(mass_error=st["worst_step_mass_error"], closure=closure, min_count=float(N[occ].min()),
                steps=st["steps"], rejected=st["rejected_steps"], min_dt_yr=st["min_dt"] / YEAR,
                worst_loss=st["worst_accepted_loss"])


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name, cfg in CASES.items():
        rc = load_config(cfg)
        out[name] = (collisional.evolve(rc, progress=False), rc.spec)
    return out


@pytest.mark.parametrize("name", list(CASES))
def test_extreme_case_keeps_mass_exact_and_counts_valid(runs, name):
    run, spec = runs[name]
    f = figures(run, spec)
    assert 40 <= f["steps"] <= 400 and f["worst_loss"] <= spec.numerics.max_loss_fraction


def test_steep_and_shallow_sfds_evolve_the_way_their_mass_sits(runs):
    """Steep: the mass is in the smallest bodies, which grind down (mass lost below the grid);
    shallow: in the largest, which mostly survive."""
    lost = {}
    for name in ("steep, slope -4.5", "shallow, slope -1.0"):
        run, _ = runs[name]
        M = run.mass[1].sum(axis=(1, 2))
        lost[name] = run.mass_flows(1)["below_grid"][-1].sum() / M[0]
    assert lost["steep, slope -4.5"] > 10 * lost["shallow, slope -1.0"]


def test_empty_bins_fill_from_larger_bodies_and_an_empty_population_stays_empty(runs):
    run, spec = runs["empty bins"]
    N = run.number[1]
    empty0 = (N[0, 0] == 0) & (np.arange(spec.grid.n) < np.flatnonzero(N[0, 0])[-1])
    assert np.count_nonzero(empty0) > 20 and np.count_nonzero(N[-1, 0][empty0] > 0) > 10
    assert np.all(N[:, 1] == 0) and np.all(run.mass[1][:, 1] == 0)


def test_a_body_larger_than_every_projectile_survives_whole(runs):
    run, spec = runs["lone 500 km body"]
    N, M = run.number[1][:, 0], run.mass[1][:, 0]
    big = spec.grid.centers > 100e3
    assert np.all(N[:, big].sum(axis=1) == 1)                        # one body, at every output
    assert np.all(np.abs(M[:, big].sum(axis=1) / M[0, big].sum() - 1) < 1e-6)   # craters only


def test_p_i_1e16_grinds_faster_and_does_not_depend_on_the_first_step(runs):
    """35 times the main belt's P_i: the grinding is that much faster (mass lost below the grid;
    measured 53 times), every bin's net loss per step stays below max_loss_fraction, and starting
    with a 10 Myr step instead of the 1 yr ramp, or drawing the counts from Poisson laws, changes
    the mass lost by less than 10 %."""
    run, spec = runs["P_i = 1e-16 km-2 yr-1"]
    ref, _ = runs["dohnanyi (reference)"]
    hard, _ = runs["P_i = 1e-16, first step 10 Myr"]
    poisson, _ = runs["P_i = 1e-16, Poisson"]
    lost = [r.mass_flows(1)["below_grid"][-1].sum() / r.mass[1][0].sum() for r in (run, ref, hard, poisson)]
    assert 20 * lost[1] < lost[0] < 0.5 and abs(lost[2] / lost[0] - 1) < 0.1 and abs(lost[3] / lost[0] - 1) < 0.1
    assert hard.stats[1]["min_dt"] == 1e7 * YEAR and hard.stats[1]["steps"] < run.stats[1]["steps"]
    assert max(r.stats[1]["worst_accepted_loss"] for r in (run, hard)) <= spec.numerics.max_loss_fraction


def test_a_swarm_too_dense_for_dt_min_stops_with_a_diagnosis_and_runs_with_a_smaller_one():
    """Slope -6 with 1.5e20 one-metre bodies: the tail below the grid (slope limited to -4) erodes
    the smallest bin by 20 % in 1e-3 yr. With the default dt_min = 1e-3 yr the run stops at t = 0
    with a one-line diagnosis; with dt_min = 1e-7 yr it runs, the budget exact."""
    cfg = _config(_power_law(-6.0, 1e20), t_end="1 Myr")
    cfg["run"]["output_every"] = "0.5 Myr"
    with pytest.raises(RuntimeError) as err:
        collisional.evolve(cfg, progress=False)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("step size fell below numerics.dt_min = 0.001 yr at t = 0 yr")
    assert re.search(r"the attempt at dt = 0\.00\d+ yr failed because bin 0 \(D = 1 m, N = 1\.5e\+20\) of population "
                     r"'belt' lost 2\d\.\d% net \(limit numerics\.max_loss_fraction = 0\.2\)", msg), msg
    cfg["numerics"]["dt_min"] = "1e-7 yr"
    rc = load_config(cfg)
    f = figures(collisional.evolve(rc, progress=False), rc.spec)
    assert f["min_dt_yr"] < 1e-3 and f["rejected"] > 0 and f["steps"] < 1000


def test_poisson_rounding_of_counts_below_1e6():
    """Every pair's expected count per step stays below 1e-6 (checked on the rates), and the
    run draws almost nothing: the SFD stays the initial one up to a few collisions."""
    cfg = load_config(CASES["Poisson, counts <= 1e-6"])
    e = Engine(cfg.spec)
    pt = e.outcomes()
    N = np.stack([p.number for p in cfg.spec.populations])
    m = pt.tp.size
    rate, phi, active = np.zeros(m), np.zeros(m), np.zeros(m, np.int64)
    acc = [np.zeros((e.npop, e.n)) for _ in range(3)]
    na = _step_rates(pt.blocks, pt.sig, pt.is_self, pt.tp, pt.pp, pt.K, pt.L, pt.G, pt.stays, pt.dlog, N,
                     np.concatenate((e.tail_counts(N)[0], N), axis=1), e.ln_mass_ratio, e.lnr, rate, phi, *acc, active)
    expected = rate * cfg.spec.numerics.dt_max
    assert na > 500 and 1e-9 < expected.max() <= 1e-6
    run = collisional.evolve(cfg.spec, seeds=list(range(1, 6)), progress=False)
    for s in run.seeds:
        figures(_one(run, s), cfg.spec)
        drawn = run.breakups(s)["count"].sum()            # every pair is listed (d_min 1 m, max_lr 1)
        assert drawn <= 3
        assert np.count_nonzero(run.number[s][-1] != run.number[s][0]) <= 10 * max(drawn, 1)


def _one(run, seed):
    """A view of ``run`` whose seed 1 is ``seed`` (for :func:`figures`)."""
    class View:
        stats = {1: run.stats[seed]}
        number = {1: run.number[seed]}
        mass = {1: run.mass[seed]}

        @staticmethod
        def mass_flows(_):
            return run.mass_flows(seed)
    return View


# ---------------------------------------------------------------------------------- bad configs
BASE = _config(_power_law(-2.5, 1e10), t_end="50 Myr")

BAD = [  # (where, key, value, the parameter and range the message must name)
    ("grid", "d_min", 0, r"grid\.d_min must be finite and > 0 km"),
    ("grid", "d_min", -1.0, r"grid\.d_min must be finite and > 0 km"),
    ("grid", "d_min", float("nan"), r"grid\.d_min must be finite and > 0 km"),
    ("grid", "d_max", "0.5 m", r"grid\.d_max must be > grid\.d_min = 0\.001 km"),
    ("grid", "mass_ratio", 0.5, r"grid\.mass_ratio must be in \(1, 100\]"),
    ("grid", "mass_ratio", "two", r"grid\.mass_ratio must be a number in \(1, 100\]"),
    ("grid", "n_bins", 10.5, r"grid\.n_bins must be an integer in \[3, 100000\]"),
    ("grid", "bins", 3, r"unknown key\(s\) bins in \[grid\] \(allowed"),
    ("", "grid", 5, r"\[grid\] must be a table"),
    ("", "colisions", {"p_i": 1}, r"unknown key\(s\) colisions in the config \(top level\) \(allowed"),
    ("population", "density", 0, r"population 'belt'\.density must be finite and > 0 kg/m3"),
    ("population", "density", float("nan"), r"population 'belt'\.density must be finite and > 0 kg/m3"),
    ("population", "densty", 2500, r"unknown key\(s\) densty in population 'belt' \(allowed"),
    ("power_law", "slope", 0.5, r"population 'belt'\.initial\.power_law\.slope must be < 0"),
    ("power_law", "slope", float("nan"), r"population 'belt'\.initial\.power_law\.slope must be < 0"),
    ("power_law", "number_at", -1e10, r"population 'belt'\.initial\.power_law\.number_at must be > 0"),
    ("power_law", "number_at", 0, r"population 'belt'\.initial\.power_law\.number_at must be > 0"),
    ("power_law", "number_at", None, r"power_law needs slope \(cumulative, < 0\) and number_at"),
    ("power_law", "d_max", 0, r"population 'belt'\.initial\.power_law\.d_max must be finite and > 0 km"),
    ("initial", "slope", -3, r"unknown key\(s\) slope in population 'belt'\.initial \(allowed"),
    ("initial", "number", [1.0] * 45 + [-1.0], r"population 'belt'\.initial\.number must be >= 0 in every bin"),
    ("initial", "number", [1.0] * 45 + [float("nan")], r"initial\.number must hold finite numbers >= 0, got nan at"),
    ("initial", "number", [1.0, 2.0], r"initial\.number must hold 46 values \(one per bin\), got 2"),
    ("initial", "mass_kg", [-1.0] * 46, r"initial\.mass_kg must be > 0 kg where number > 0"),
    ("initial", "mass_kg", [0.1 * 2500 * np.pi / 6] + [1.0] * 45,
     r"initial\.mass_kg / number \(the mean body\) of bin 1 must lie in its mass edges \[925\.6, 1851\) kg, got 130\.9"),
    ("collisions", "p_i", -2.86e-18, r"collisions\.p_i must be >= 0 km-2 yr-1"),
    ("collisions", "p_i", "nan km-2 yr-1", r"collisions\.p_i must be >= 0 km-2 yr-1"),
    ("collisions", "p_i", "2.86e-18 km/s", r"collisions\.p_i must be convertible to km-2 yr-1"),
    ("collisions", "v_imp", 0, r"collisions\.v_imp must be finite and > 0 km/s"),
    ("run", "t_end", "-1 Gyr", r"run\.t_end must be later than run\.t_start = 0 yr"),
    ("run", "output_every", 0, r"run\.output_every must be finite and > 0 yr"),
    ("run", "seeds", [-1], r"run\.seeds must be a non-empty list of integers >= 0"),
    ("numerics", "max_loss_fraction", 1.5, r"numerics\.max_loss_fraction must be in \(0, 1\)"),
    ("numerics", "dt_min", "20 Myr", r"numerics\.dt_min must be <= numerics\.dt_max = 1e\+07 yr"),
    ("numerics", "dt_growth", "fast", r"numerics\.dt_growth must be a number in \[1, 10\]"),
    ("numerics", "max_steps", 0, r"numerics\.max_steps must be an integer >= 1"),
    ("numerics", "min_events", -1, r"numerics\.min_events must be >= 0"),
    ("numerics", "rounding", "nearest", r"numerics\.rounding must be 'stochastic' or 'poisson'"),
    ("tail", "max_bins", -1, r"tail\.max_bins must be an integer in \[0, 200\]"),
    ("tail", "slope_range", [-1.0, -4.0], r"tail\.slope_range must satisfy -10 <= low < high < 0"),
    ("fragments", "small_slope", -3.5, r"fragments\.small_slope must be in \(-3, 0\)"),
    ("fragments", "tail_normalisation", "boulder", r"fragments\.tail_normalisation must be one of \('mass', "),
    ("fragments", "tail_turnover", "boulder", r"fragments\.tail_turnover must be one of \('exact', "),
    ("fragments", "impact_angle", 95, r"fragments\.impact_angle must be in \[0, 89\] deg"),
    ("fragments", "relation", "nope", r"\[fragments\] unknown relation 'nope'; available"),
    ("breakups", "max_lr_fraction", 0, r"breakups\.max_lr_fraction must be in \(0, 1\]"),
]


def _toml(value, key=""):
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float) and np.isnan(value):
        return "nan"
    return repr(value)


def _write(cfg, path):
    lines = []
    for sec, body in cfg.items():
        if sec == "population":
            for p in body:
                lines.append("[[population]]")
                lines += [f"{k} = {_toml(v)}" for k, v in p.items()]
        elif isinstance(body, dict):
            lines.append(f"[{sec}]")
            lines += [f"{k} = {_toml(v)}" for k, v in body.items()]
    top = [f"{k} = {_toml(v)}" for k, v in cfg.items() if not isinstance(v, (dict, list))]
    path.write_text("\n".join(top + lines) + "\n")


def _bad(where, key, value):
    import copy
    cfg = copy.deepcopy(BASE)
    pop = cfg["population"][0]
    tables = {"": cfg, "population": pop, "initial": pop["initial"], "power_law": pop["initial"]["power_law"]}
    table = tables[where] if where in tables else cfg.setdefault(where, {})
    if where == "initial" and key in ("number", "mass_kg"):
        pop["initial"] = table = {"number": [1.0] * 46} if key == "mass_kg" else {}
    if value is None:
        del table[key]
    else:
        table[key] = value
    if key == "n_bins":
        del cfg["grid"]["mass_ratio"]
    return cfg


@pytest.mark.parametrize("where, key, value, message", BAD, ids=[f"{w}.{k}={v!r}"[:40] for w, k, v, _ in BAD])
def test_a_bad_config_gets_one_line_naming_parameter_range_and_file(tmp_path, where, key, value, message):
    path = tmp_path / "bad.toml"
    _write(_bad(where, key, value), path)
    with pytest.raises(ValueError) as err:
        load_config(path)
    text = str(err.value)
    assert "\n" not in text and text.startswith(f"{path}: ") and re.search(message, text), text


def test_the_good_base_config_loads(tmp_path):
    path = tmp_path / "good.toml"
    _write(BASE, path)
    assert load_config(path).spec.grid.n == 46


def test_cli_prints_one_line_for_a_bad_config_and_for_a_run_that_stops(tmp_path, capsys):
    """Exit 2 and one line on stderr, no traceback: a bad config, and a run the engine stops
    (here at numerics.max_steps), which writes no output."""
    from breakups.cli import main
    bad = tmp_path / "bad.toml"
    _write(_bad("grid", "d_min", -1.0), bad)
    assert main(["evolve", str(bad), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(bad) in err and "grid.d_min must be finite and > 0 km" in err
    stop = tmp_path / "stop.toml"
    _write(_config(_power_law(-2.5, 1e10), t_end="50 Myr", numerics={"max_steps": 5}), stop)
    assert main(["evolve", str(stop), "--no-progress", "--output", str(tmp_path / "stop.h5")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "after 5 steps (numerics.max_steps)" in err
    assert not (tmp_path / "stop.h5").exists()
