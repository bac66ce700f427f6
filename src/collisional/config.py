"""The TOML configuration of a collisional run (documented in README.md, section
"Collisional model: configuration").

:func:`load_config` takes a path to a TOML file or a dict of the same structure and returns a
:class:`RunConfig` holding a validated :class:`collisional.evolution.ModelSpec` and the run
options. File paths in the config are relative to the config file (or to ``base_dir`` for a
dict) or absolute. Values with units are numbers in the unit each key documents, or strings
with a unit (``"1.4 Gyr"``, ``"2.86e-18 km-2 yr-1"``), converted with astropy.
"""
from __future__ import annotations

import copy
import functools
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from breakups.settings import check_integer, check_keys, quantity, read_toml  # noqa: F401  (quantity: public here too)
from fits.units import positive
from collisional import boulder
from collisional.bins import Grid
from collisional.evolution import YEAR, ModelSpec, Numerics, TailSpec
from collisional.fragmentation import BlendedRelation, FragmentationModel
from collisional.outcomes import TAIL_NORMALISATIONS, TAIL_TURNOVERS
from collisional.populations import (ConstantQStar, Population, PowerLawQStar, initial_from_bins,
                                     initial_from_cumulative, initial_power_law)

#: Defaults of the issue and the Boulder inputs: main belt on main belt.
DEFAULT_P_I = 2.86e-18     # km^-2 yr^-1
DEFAULT_V_IMP = 5.77       # km/s

_SECTIONS = {"run", "grid", "numerics", "tail", "fragments", "collisions", "breakups", "population",
             "transport", "plot"}


def _num(value, name: str, allowed: str) -> float:
    """A TOML number (not a bool) as a float; ``allowed`` (e.g. "in (0, 1)", checked where the value
    is used) goes into the error."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number {allowed}, got {value!r}")
    return float(value)


@dataclass
class RunConfig:
    """A validated run: the model, the seeds, where to write, and what to report."""

    spec: ModelSpec
    seeds: list
    output: Path | None
    scatter_diameters: np.ndarray          # [m]
    source: dict                           # the config as given (paths resolved), for the record
    base_dir: Path
    plot: dict = field(default_factory=dict)

    @property
    def fingerprint(self) -> str:
        """Hash of the physical inputs (not the seeds or output path): resuming needs a match."""
        src = copy.deepcopy(self.source)
        src.get("run", {}).pop("seeds", None)
        src.get("run", {}).pop("n_seeds", None)
        src.get("run", {}).pop("seed", None)
        src.get("run", {}).pop("output", None)
        return hashlib.sha256(json.dumps(src, sort_keys=True, default=_stable).encode()).hexdigest()[:16]


def _stable(obj) -> str:
    """A JSON stand-in for objects in a config (e.g. a relation instance), without addresses."""
    name = getattr(obj, "name", None)
    coeff = getattr(obj, "coefficients", None)
    return f"{type(obj).__module__}.{type(obj).__qualname__}({name!r}, {coeff!r})"


def load_config(config, *, base_dir=None) -> RunConfig:
    """Read a TOML path or a dict into a :class:`RunConfig`."""
    if isinstance(config, (str, Path)):
        path = Path(config)
        if not path.is_file():
            raise FileNotFoundError(f"config file not found: {path}")
        raw, _ = read_toml(path)
        base = path.resolve().parent
        try:
            return _build(raw, base)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None
        except FileNotFoundError as exc:
            raise FileNotFoundError(f"{path}: {exc}") from None
    elif isinstance(config, dict):
        raw = copy.deepcopy(config)
        base = Path(base_dir).resolve() if base_dir is not None else Path.cwd()
    else:
        raise ValueError(f"config must be a TOML path or a dict, got {type(config).__name__}")
    return _build(raw, base)


class _Paths:
    def __init__(self, base: Path):
        self.base = base

    def __call__(self, value, name: str, *, must_exist: bool = True) -> Path:
        if not isinstance(value, (str, Path)):
            raise ValueError(f"{name} must be a file path, got {value!r}")
        p = Path(value).expanduser()
        p = p if p.is_absolute() else (self.base / p)
        if must_exist and not p.exists():
            raise FileNotFoundError(f"{name}: file not found: {p}")
        return p.resolve() if must_exist else p


def _build(raw: dict, base: Path) -> RunConfig:
    check_keys(raw, _SECTIONS, "the config (top level)")
    path = _Paths(base)
    source = copy.deepcopy(raw)
    run = raw.get("run", {})
    check_keys(run, {"t_start", "t_end", "output_every", "output_times", "seed", "seeds", "n_seeds", "output",
                      "scatter_diameters_km"}, "[run]")
    if "t_end" not in run:
        raise ValueError("[run] needs t_end (e.g. t_end = \"1.4 Gyr\"; a number is in years)")
    t_start = quantity(run.get("t_start", 0.0), "yr", "run.t_start") * YEAR
    t_end = quantity(run["t_end"], "yr", "run.t_end") * YEAR
    if not t_end > t_start:
        raise ValueError(f"run.t_end must be later than run.t_start = {t_start / YEAR:g} yr, got {run['t_end']!r}")
    if "output_times" in run:
        outs = np.array([quantity(v, "yr", "run.output_times") * YEAR for v in run["output_times"]])
    elif "output_every" in run:
        every = positive(run["output_every"], "yr", "run.output_every") * YEAR
        outs = t_start + every * np.arange(1, int(np.floor((t_end - t_start) / every * (1 + 1e-12))) + 1)
    else:
        outs = np.linspace(t_start, t_end, 11)[1:]
    seeds = _seeds(run)
    output = None if run.get("output") in (None, "") else path(run["output"], "run.output", must_exist=False)
    scatter_d = np.array([positive(d, "km", "run.scatter_diameters_km") for d in
                          run.get("scatter_diameters_km", [1.0, 10.0, 100.0])]) * 1e3

    pops_raw = raw.get("population", [])
    if isinstance(pops_raw, dict):
        pops_raw = [pops_raw]
    if not pops_raw or not isinstance(pops_raw, list) or not all(isinstance(q, dict) for q in pops_raw):
        raise ValueError("the config needs at least one [[population]] table")
    names = [p.get("name") for p in pops_raw]
    if any(not isinstance(n, str) or not n for n in names) or len(set(names)) != len(names):
        raise ValueError(f"every [[population]] needs a unique non-empty name, got {names}")

    grid = _grid(raw.get("grid", {}), pops_raw, path)
    populations = [_population(p, i, grid, path) for i, p in enumerate(pops_raw)]
    p_i, v_imp = _collisions(raw.get("collisions", {}), names, path)
    transport = _transport(raw.get("transport"), names, path)
    numerics = _numerics(raw.get("numerics", {}))
    tail = _tail(raw.get("tail", {}))
    frag, small_slope, tail_norm, tail_turn, sample, tabulate = _fragments(raw.get("fragments", {}))
    br = raw.get("breakups", {})
    check_keys(br, {"d_min", "max_lr_fraction"}, "[breakups]")
    spec = ModelSpec(grid=grid, populations=populations, p_i=p_i, v_imp=v_imp, fragmentation=frag,
                     t_end=t_end, output_times=outs, t_start=t_start, numerics=numerics, tail=tail,
                     transport=transport, small_slope=small_slope, tail_normalisation=tail_norm,
                     tail_turnover=tail_turn,
                     sample_relation=sample, tabulate_relation=tabulate,
                     breakup_d_min=positive(br.get("d_min", 100.0), "km", "breakups.d_min") * 1e3,
                     breakup_max_lr=_num(br.get("max_lr_fraction", 0.5), "breakups.max_lr_fraction", "in (0, 1]"))
    spec.validate()
    plot = raw.get("plot", {})
    check_keys(plot, {"file", "times", "population", "populations"}, "[plot]")
    if "file" in plot:
        plot = dict(plot, file=str(path(plot["file"], "plot.file", must_exist=False)))
    return RunConfig(spec, seeds, output, scatter_d, _resolved(source, path), base, plot)


def _resolved(source: dict, path: _Paths) -> dict:
    """The config with every file path made absolute (what the output records)."""
    def walk(obj, key=""):
        if isinstance(obj, dict):
            return {k: walk(v, k) for k, v in obj.items()}
        if isinstance(obj, list):
            return [walk(v, key) for v in obj]
        if isinstance(obj, str) and key in _PATH_KEYS:
            return str(path(obj, key, must_exist=False))
        return obj
    return walk(source)


_PATH_KEYS = {"boulder_ib", "boulder_sfd", "cumulative", "table", "boulder_yarko", "boulder_pop_decay",
              "boulder_phys_par", "boulder_collprob", "boulder_transport", "observed", "output", "file", "path"}


def _seeds(run: dict) -> list:
    if "seeds" in run:
        seeds = run["seeds"]
        if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) and s >= 0 for s in seeds):
            raise ValueError(f"run.seeds must be a non-empty list of integers >= 0, got {seeds!r}")
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"run.seeds must be distinct, got {seeds!r}")
        return list(seeds)
    first = run.get("seed", 1)
    n = run.get("n_seeds", 1)
    if not (isinstance(first, int) and first >= 0):
        raise ValueError(f"run.seed must be an integer >= 0, got {first!r}")
    if not (isinstance(n, int) and 1 <= n <= 100000):
        raise ValueError(f"run.n_seeds must be an integer in [1, 100000], got {n!r}")
    return list(range(first, first + n))


def _grid(g: dict, pops_raw: list, path) -> Grid:
    check_keys(g, {"d_min", "d_max", "mass_ratio", "n_bins", "boulder_ib", "index"}, "[grid]")
    if "boulder_ib" in g:
        bins = boulder.read_ib(path(g["boulder_ib"], "grid.boulder_ib"))
        i = check_integer(g.get("index", 1), "grid.index", 1) - 1
        if not 0 <= i < len(bins):
            raise ValueError(f"grid.index must be in [1, {len(bins)}], got {i + 1}")
        return Grid(bins[i].diameter)
    if g:
        d_min = positive(g.get("d_min", "1 m"), "km", "grid.d_min") * 1e3
        d_max = None if "d_max" not in g else positive(g["d_max"], "km", "grid.d_max") * 1e3
        if d_max is not None and not d_max > d_min:
            raise ValueError(f"grid.d_max must be > grid.d_min = {d_min / 1e3:g} km, got {g['d_max']!r}")
        ratio = None if "mass_ratio" not in g else _num(g["mass_ratio"], "grid.mass_ratio", "in (1, 100]")
        if ratio is not None and not 1.0 < ratio <= 100.0:
            raise ValueError(f"grid.mass_ratio must be in (1, 100], got {g['mass_ratio']!r}")
        n_bins = None if "n_bins" not in g else check_integer(g["n_bins"], "grid.n_bins", 3, 100000)
        if (d_max is None and n_bins is None) or (ratio is None and (n_bins is None or d_max is None)):
            raise ValueError("[grid] needs d_min with mass_ratio and d_max (or n_bins), or n_bins with d_max")
        return Grid.logarithmic(d_min, d_max, mass_ratio=ratio, n_bins=n_bins)
    # default: the bins of the first population given as Boulder bins
    for p in pops_raw:
        ini = p.get("initial", {})
        if "boulder_ib" in ini:
            bins = boulder.read_ib(path(ini["boulder_ib"], "initial.boulder_ib"))
            i = check_integer(ini.get("index", 1), "initial.index", 1, len(bins)) - 1
            return Grid(bins[i].diameter)
        if "boulder_sfd" in ini:
            return Grid(boulder.read_sfd_edited(path(ini["boulder_sfd"], "initial.boulder_sfd")).diameter)
    raise ValueError("no [grid] given and no population has Boulder bins to take it from: give "
                     "[grid] d_min, d_max (km) and mass_ratio or n_bins")


def _qstar(q, name, index, path):
    where = f"population {name!r} qstar"
    if isinstance(q, str):
        import fits
        if q not in fits.QD_LAWS:
            raise ValueError(f"{where}: unknown law {q!r}; named laws: {sorted(fits.QD_LAWS)}")
        return fits.QD_LAWS[q], None
    if not isinstance(q, dict):
        raise ValueError(f"{where} must be a law name or a table, got {q!r}")
    if "boulder_phys_par" in q:
        check_keys(q, {"boulder_phys_par", "index"}, where)
        rows = boulder.read_phys_par(path(q["boulder_phys_par"], f"{where}.boulder_phys_par"))
        i = check_integer(q.get("index", index + 1), f"{where}.index", 1) - 1
        if not 0 <= i < len(rows):
            raise ValueError(f"{where}.index must be in [1, {len(rows)}], got {i + 1}")
        return rows[i].qstar, rows[i].density
    if "law" in q:
        return _qstar(q["law"], name, index, path)
    if "constant" in q:
        check_keys(q, {"constant"}, where)
        return ConstantQStar(positive(q["constant"], "J/kg", f"{where}.constant")), None
    if "s" in q:
        check_keys(q, {"q_ref", "d_ref", "s"}, where)
        return PowerLawQStar(positive(q.get("q_ref", 1e3), "J/kg", f"{where}.q_ref"),
                             positive(q.get("d_ref", 1.0), "km", f"{where}.d_ref") * 1e3,
                             _num(q["s"], f"{where}.s", "(the exponent)")), None
    if "Q0" in q:
        import fits
        check_keys(q, {"Q0", "a", "B", "b", "rho", "divisor"}, where)
        return fits.QDStarLaw(float(q["Q0"]), float(q["a"]), float(q["B"]), float(q["b"]), float(q["rho"]),
                              float(q.get("divisor", 1.0)), name=f"{name} (config)"), None
    raise ValueError(f"{where}: give a law name, boulder_phys_par, constant, (q_ref, d_ref, s) or "
                     "(Q0, a, B, b, rho[, divisor]) in cgs")


def _population(p: dict, index: int, grid: Grid, path) -> Population:
    name = p["name"]
    where = f"population {name!r}"
    check_keys(p, {"name", "density", "qstar", "initial", "decay", "population_decay", "observed"}, where)
    if "qstar" not in p:
        raise ValueError(f"{where} needs qstar (e.g. qstar = \"benz_asphaug_1999\")")
    law, rho_file = _qstar(p["qstar"], name, index, path)
    if "density" in p:
        rho = positive(p["density"], "kg/m3", f"{where}.density")
    elif rho_file is not None:
        rho = rho_file
    else:
        raise ValueError(f"{where} needs a density (kg/m3) or a qstar from boulder_phys_par")
    N, M = _initial(p.get("initial"), grid, rho, where, index, path)
    decay = None
    extrapolate = False
    if "decay" in p:
        d = p["decay"]
        check_keys(d, {"table", "boulder_yarko", "index", "extrapolate", "interpolation"}, f"{where}.decay")
        extrapolate = bool(d.get("extrapolate", False))
        interp = d.get("interpolation", "log")
        if interp not in boulder.DECAY_INTERPOLATIONS:
            raise ValueError(f"{where}.decay.interpolation must be one of {boulder.DECAY_INTERPOLATIONS}, "
                             f"got {interp!r}")
        if "table" in d:
            decay = boulder.read_decay_table(path(d["table"], f"{where}.decay.table"), interp)
        elif "boulder_yarko" in d:
            listed = boulder.read_yarko_list(path(d["boulder_yarko"], f"{where}.decay.boulder_yarko"))
            i = check_integer(d.get("index", index + 1), f"{where}.decay.index", 1) - 1
            if not 0 <= i < len(listed):
                raise ValueError(f"{where}.decay.index must be in [1, {len(listed)}]")
            f = listed[i]
            if not f.exists():  # the shared copies carry the list file's prefix (test_flora_...)
                lst = Path(d["boulder_yarko"]).name
                prefix = lst[: lst.find("yarko")] if "yarko" in lst else ""
                f = f.parent / (prefix + f.name)
            decay = boulder.read_decay_table(path(str(f), f"{where}.decay (listed table)"), interp)
        else:
            raise ValueError(f"{where}.decay needs table or boulder_yarko")
    pop_decay = None
    if "population_decay" in p:
        d = p["population_decay"]
        check_keys(d, {"boulder_pop_decay", "column"}, f"{where}.population_decay")
        table = boulder.read_pop_decay(path(d["boulder_pop_decay"], f"{where}.population_decay"))
        col = check_integer(d.get("column", index + 1), f"{where}.population_decay.column", 1) - 1
        if not 0 <= col < table.factor.shape[1]:
            raise ValueError(f"{where}.population_decay.column must be in [1, {table.factor.shape[1]}]")
        pop_decay = functools.partial(table.fraction_removed, col)     # picklable, for --jobs
    observed = None
    if "observed" in p:
        o = p["observed"]
        if isinstance(o, str):
            o = {"path": o}
        check_keys(o, {"path", "log10"}, f"{where}.observed")
        import fits
        observed = fits.read_cumulative_sfd(path(o["path"], f"{where}.observed"), log10=bool(o.get("log10", False)))
    return Population(name, rho, law, N, M, decay=decay, decay_extrapolate=extrapolate,
                      population_decay=pop_decay, observed=observed)


def _initial(ini, grid: Grid, rho: float, where: str, index: int, path):
    if not isinstance(ini, dict) or not ini:
        raise ValueError(f"{where} needs initial = {{...}} (boulder_ib, boulder_sfd, cumulative, power_law, "
                         "or diameters + number)")
    w = f"{where}.initial"
    if "boulder_ib" in ini:
        check_keys(ini, {"boulder_ib", "index"}, w)
        bins = boulder.read_ib(path(ini["boulder_ib"], f"{w}.boulder_ib"))
        i = check_integer(ini.get("index", index + 1), f"{w}.index", 1) - 1
        if not 0 <= i < len(bins):
            raise ValueError(f"{w}.index must be in [1, {len(bins)}], got {i + 1}")
        b = bins[i]
        return initial_from_bins(grid, rho, b.diameter, b.number, b.bin_mass)
    if "boulder_sfd" in ini:
        check_keys(ini, {"boulder_sfd"}, w)
        s = boulder.read_sfd_edited(path(ini["boulder_sfd"], f"{w}.boulder_sfd"))
        return initial_from_bins(grid, rho, s.diameter, s.number)
    if "cumulative" in ini:
        check_keys(ini, {"cumulative", "log10", "unit", "scale"}, w)
        import fits
        unit = positive(ini.get("unit", 1.0), "km", f"{w}.unit") * 1e3
        sfd = fits.read_cumulative_sfd(path(ini["cumulative"], f"{w}.cumulative"),
                                       log10=bool(ini.get("log10", False)), unit=unit)
        if "scale" in ini:
            scale = _num(ini["scale"], f"{w}.scale", "> 0")
            if not (np.isfinite(scale) and scale > 0):
                raise ValueError(f"{w}.scale must be > 0, got {ini['scale']!r}")
            sfd = sfd.scaled(scale)
        return initial_from_cumulative(grid, rho, sfd)
    if "power_law" in ini:
        check_keys(ini, {"power_law"}, w)
        pl = ini["power_law"]
        w = f"{w}.power_law"
        check_keys(pl, {"slope", "number_at", "diameter_at", "d_max"}, w)
        if "slope" not in pl or "number_at" not in pl:
            raise ValueError(f"{w} needs slope (cumulative, < 0) and number_at (bodies >= diameter_at, > 0)")
        slope = _num(pl["slope"], f"{w}.slope", "< 0")
        if not (np.isfinite(slope) and slope < 0):
            raise ValueError(f"{w}.slope must be < 0 (cumulative N(>=D) ~ D^slope), got {pl['slope']!r}")
        number_at = _num(pl["number_at"], f"{w}.number_at", "> 0")
        if not (np.isfinite(number_at) and number_at > 0):
            raise ValueError(f"{w}.number_at must be > 0, got {pl['number_at']!r}")
        return initial_power_law(grid, rho, slope=slope, number_at=number_at,
                                 diameter_at=positive(pl.get("diameter_at", 1.0), "km", f"{w}.diameter_at") * 1e3,
                                 d_max=None if "d_max" not in pl else positive(pl["d_max"], "km", f"{w}.d_max") * 1e3)
    if "number" in ini:
        check_keys(ini, {"number", "diameters_km", "mass_kg"}, w)
        d = _array(ini["diameters_km"], f"{w}.diameters_km", "> 0 km") * 1e3 if "diameters_km" in ini else grid.centers
        if "diameters_km" in ini and not (np.all(d > 0) and d.size >= 2):
            raise ValueError(f"{w}.diameters_km must hold at least two diameters > 0 km")
        n = _array(ini["number"], f"{w}.number", ">= 0", size=d.size)
        if np.any(n < 0):
            raise ValueError(f"{w}.number must be >= 0 in every bin, got {n[n < 0][0]:g}")
        m = None
        if "mass_kg" in ini:
            m = _array(ini["mass_kg"], f"{w}.mass_kg", ">= 0 kg", size=d.size)
            if np.any(m < 0) or np.any((m > 0) != (n > 0)):
                raise ValueError(f"{w}.mass_kg must be > 0 kg where number > 0 and 0 where it is 0")
            if "diameters_km" not in ini:      # the grid's own bins: each mean body inside its bin
                me = grid.mass_edges(rho)
                with np.errstate(divide="ignore", invalid="ignore"):
                    out = (n > 0) & ~((m / n >= me[:-1] * (1 - 1e-9)) & (m / n < me[1:] * (1 + 1e-9)))
                if np.any(out):
                    k = int(np.flatnonzero(out)[0])
                    raise ValueError(f"{w}.mass_kg / number (the mean body) of bin {k + 1} must lie in its mass edges "
                                     f"[{me[k]:.4g}, {me[k + 1]:.4g}) kg, got {m[k] / n[k]:.4g} kg")
        return initial_from_bins(grid, rho, d, n, m)
    raise ValueError(f"{w}: give boulder_ib, boulder_sfd, cumulative, power_law, or number (+ diameters_km)")


def _array(value, name: str, allowed: str, size: int | None = None) -> np.ndarray:
    """A TOML list of finite numbers (``size`` of them, if given) as a float array."""
    if not isinstance(value, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise ValueError(f"{name} must be a list of numbers {allowed}, got {value!r}")
    a = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        i = int(np.flatnonzero(~np.isfinite(a))[0])
        raise ValueError(f"{name} must hold finite numbers {allowed}, got {a[i]} at position {i + 1}")
    if size is not None and a.size != size:
        raise ValueError(f"{name} must hold {size} values (one per bin), got {a.size}")
    return a


def _collisions(c: dict, names: list, path):
    n = len(names)
    p_i = np.full((n, n), DEFAULT_P_I)
    v = np.full((n, n), DEFAULT_V_IMP)
    check_keys(c, {"boulder_collprob", "pair", "p_i", "v_imp"}, "[collisions]")
    if "p_i" in c:
        p_i[:] = quantity(c["p_i"], "km-2 yr-1", "collisions.p_i")
        if not (np.isfinite(p_i).all() and (p_i >= 0).all()):
            raise ValueError(f"collisions.p_i must be >= 0 km-2 yr-1 (0 switches collisions off), got {c['p_i']!r}")
    if "v_imp" in c:
        v[:] = positive(c["v_imp"], "km/s", "collisions.v_imp")
    if "boulder_collprob" in c:
        m = boulder.read_collprob(path(c["boulder_collprob"], "collisions.boulder_collprob"))
        k = m.p_i.shape[0]
        if k < n:
            raise ValueError(f"collisions.boulder_collprob holds {k} populations, the config has {n}")
        p_i = m.p_i[:n, :n] * 1e6 * YEAR          # back to km^-2 yr^-1 here, SI below
        v = m.v_imp[:n, :n] / 1e3
    for pr in c.get("pair", []):
        check_keys(pr, {"projectile", "target", "p_i", "v_imp", "symmetric"}, "[[collisions.pair]]")
        try:
            i, j = names.index(pr["projectile"]), names.index(pr["target"])
        except (KeyError, ValueError):
            raise ValueError(f"[[collisions.pair]] needs projectile and target among {names}, got {pr}") from None
        pij = quantity(pr.get("p_i", p_i[i, j]), "km-2 yr-1", "collisions.pair.p_i")
        if not (np.isfinite(pij) and pij >= 0):
            raise ValueError(f"collisions.pair.p_i must be >= 0 km-2 yr-1 (0 switches the pair off), got {pr['p_i']!r}")
        vij = positive(pr.get("v_imp", v[i, j]), "km/s", "collisions.pair.v_imp")
        p_i[i, j], v[i, j] = pij, vij
        if pr.get("symmetric", True):
            p_i[j, i], v[j, i] = pij, vij
    return p_i / 1e6 / YEAR, v * 1e3


def _transport(t, names, path):
    if t is None:
        return None
    n = len(names)
    if isinstance(t, dict) and "boulder_transport" in t:
        return boulder.read_transport(path(t["boulder_transport"], "transport.boulder_transport"), n)
    if isinstance(t, dict) and "matrix" in t:
        m = np.asarray(t["matrix"], dtype=float)
        if m.shape != (n, n):
            raise ValueError(f"transport.matrix must be {n}x{n}, got {m.shape}")
        return m
    raise ValueError("[transport] needs boulder_transport = \"file\" or matrix = [[...], ...]")


def _numerics(d: dict) -> Numerics:
    check_keys(d, {"dt_max", "dt_initial", "dt_min", "dt_growth", "max_loss_fraction", "target_loss_fraction",
                    "min_events", "max_courant", "rounding", "max_steps", "threads"}, "[numerics]")
    num = Numerics()
    for k in ("dt_max", "dt_initial", "dt_min"):
        if k in d:
            setattr(num, k, positive(d[k], "yr", f"numerics.{k}") * YEAR)
    allowed = {"dt_growth": "in [1, 10]", "max_loss_fraction": "in (0, 1)", "target_loss_fraction":
               "in (0, max_loss_fraction]", "min_events": ">= 0", "max_courant": "in (0, 1]"}
    for k, a in allowed.items():
        if k in d:
            setattr(num, k, _num(d[k], f"numerics.{k}", a))
    if "rounding" in d:
        num.rounding = d["rounding"]
    if "max_steps" in d:
        num.max_steps = check_integer(d["max_steps"], "numerics.max_steps", 1)
    if "threads" in d:
        num.threads = check_integer(d["threads"], "numerics.threads", 0)
    num.validate()
    return num


def _tail(d: dict) -> TailSpec:
    check_keys(d, {"enabled", "mass_ratio", "q_star", "safety", "fit_decades", "max_bins", "slope_range",
                    "skip_mass_adding"}, "[tail]")
    t = TailSpec()
    if "enabled" in d:
        t.enabled = bool(d["enabled"])
    if "skip_mass_adding" in d:
        t.skip_mass_adding = bool(d["skip_mass_adding"])
    for k, a in (("mass_ratio", "in (1, 100]"), ("safety", ">= 1"), ("fit_decades", "in [0.1, 5]")):
        if k in d:
            setattr(t, k, _num(d[k], f"tail.{k}", a))
    if "q_star" in d and d["q_star"] != "law":
        t.q_star = positive(d["q_star"], "J/kg", "tail.q_star")
    if "max_bins" in d:
        t.max_bins = check_integer(d["max_bins"], "tail.max_bins", 0, 200)
    if "slope_range" in d:
        t.slope_range = tuple(float(x) for x in _array(d["slope_range"], "tail.slope_range",
                                                        "(low, high), -10 <= low < high < 0", size=2))
    t.validate()
    return t


def _fragments(d: dict):
    check_keys(d, {"relation", "blend", "energy", "impact_angle", "relation_speed", "small_slope",
                    "tail_normalisation", "tail_turnover", "sample_coefficients", "tabulate"}, "[fragments]")
    if "blend" in d:
        b = d["blend"]
        check_keys(b, {"small", "large", "d_small", "d_large"}, "fragments.blend")
        import fits
        relation = BlendedRelation(fits.relations.get(b.get("small", "sevecek2017")),
                                   fits.relations.get(b.get("large", "morbidelli2009")),
                                   positive(b.get("d_small", 10.0), "km", "blend.d_small") * 1e3,
                                   positive(b.get("d_large", 100.0), "km", "blend.d_large") * 1e3)
    else:
        relation = d.get("relation", "sevecek2017")
    speed = d.get("relation_speed")
    angle = _num(d.get("impact_angle", 45.0), "fragments.impact_angle", "in [0, 89] deg")
    if not 0.0 <= angle <= 89.0:
        raise ValueError(f"fragments.impact_angle must be in [0, 89] deg, got {d['impact_angle']!r}")
    speed = None if speed is None else positive(speed, "km/s", "fragments.relation_speed") * 1e3
    try:
        frag = FragmentationModel(relation, energy=d.get("energy", "auto"), impact_angle=angle, relation_speed=speed)
    except ValueError as exc:
        raise ValueError(f"[fragments] {exc}") from None
    slope = _num(d.get("small_slope", -2.5), "fragments.small_slope", "in (-3, 0)")
    if not -3.0 < slope < 0.0:
        raise ValueError(f"fragments.small_slope must be in (-3, 0), got {d['small_slope']!r}")
    norm = d.get("tail_normalisation", "mass")
    if norm not in TAIL_NORMALISATIONS:
        raise ValueError(f"fragments.tail_normalisation must be one of {TAIL_NORMALISATIONS}, got {norm!r}")
    turn = d.get("tail_turnover", "exact")
    if turn not in TAIL_TURNOVERS:
        raise ValueError(f"fragments.tail_turnover must be one of {TAIL_TURNOVERS}, got {turn!r}")
    return frag, slope, norm, turn, bool(d.get("sample_coefficients", False)), bool(d.get("tabulate", True))


def spec_summary(cfg: RunConfig) -> str:
    s = cfg.spec
    lines = [f"grid: {s.grid.describe()}", f"relation: {s.fragmentation.name} (energy {s.fragmentation.energy})",
             f"time: {s.t_start / YEAR:g}-{s.t_end / YEAR:.4g} yr, {s.output_times.size} outputs, seeds {cfg.seeds}"]
    for p in s.populations:
        n = p.number.sum()
        lines.append(f"population {p.name}: rho {p.density:g} kg/m3, {n:.4g} bodies, "
                     f"mass {p.mass.sum():.4g} kg, largest D {s.grid.centers[np.flatnonzero(p.number)[-1]] / 1e3:.4g} km"
                     if n > 0 else f"population {p.name}: empty")
    return "\n".join(lines)
