"""Results of a collisional run in memory (:class:`Run`) and on disk (HDF5).

File layout (``format = "asteroid-breakups/collisional-run"``, version 1)::

    /                    attrs: format, version, code_version, created, fingerprint,
                                config_json (the config, paths resolved), config_toml (as given)
    /grid/centers, /grid/edges                      [m]
    /populations         attrs: names (JSON), densities [kg m^-3]
    /seeds/<seed>/times                             [s]
    /seeds/<seed>/number, /seeds/<seed>/mass        (times, populations, bins) [-, kg]
    /seeds/<seed>/budget/<flow>                     (times, populations) [kg], cumulative
    /seeds/<seed>/breakups                          compound table, see evolution.BREAKUP_DTYPE
    /seeds/<seed>        attrs: stats (JSON)
    /scatter/diameters                              [m]
    /scatter/<population>/{mean,std,min,max,median} (times, diameters): N(>=D) across seeds

Files are written to a temporary name and moved into place (``os.replace``).
"""
from __future__ import annotations

import json
import os
import tempfile
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from collisional.evolution import BREAKUP_DTYPE, BUDGET_KEYS, YEAR, SeedResult

FORMAT = "asteroid-breakups/collisional-run"
FORMAT_VERSION = 1


@dataclass
class Run:
    """Every seed's SFDs, mass flows and breakups, with the inputs that made them.

    ``times`` [s] are the output times (``times_yr`` in years); ``number[seed]`` and
    ``mass[seed]`` are (times, populations, bins) arrays on the grid ``centers``/``edges`` [m].
    """

    populations: list
    densities: np.ndarray
    centers: np.ndarray
    edges: np.ndarray
    times: np.ndarray
    seeds: list
    number: dict
    mass: dict
    budget: dict
    breakups_by_seed: dict
    stats: dict
    config: dict = field(default_factory=dict)
    config_toml: str = ""
    fingerprint: str = ""
    code_version: str = ""
    scatter_diameters: np.ndarray = field(default_factory=lambda: np.array([1e3, 1e4, 1e5]))

    @classmethod
    def from_results(cls, results: list[SeedResult], cfg, *, config_toml: str = "") -> "Run":
        from breakups import __version__
        spec = cfg.spec
        return cls(
            populations=[p.name for p in spec.populations],
            densities=np.array([p.density for p in spec.populations]),
            centers=spec.grid.centers.copy(), edges=spec.grid.edges.copy(),
            times=results[0].times.copy() if results else np.concatenate(([spec.t_start], spec.output_times)),
            seeds=[r.seed for r in results],
            number={r.seed: r.number for r in results}, mass={r.seed: r.mass for r in results},
            budget={r.seed: r.budget for r in results}, breakups_by_seed={r.seed: r.breakups for r in results},
            stats={r.seed: r.stats for r in results}, config=cfg.source, config_toml=config_toml,
            fingerprint=cfg.fingerprint, code_version=__version__, scatter_diameters=cfg.scatter_diameters.copy())

    # ---- lookups ---------------------------------------------------------------------------
    @property
    def times_yr(self) -> np.ndarray:
        return self.times / YEAR

    def _pop(self, population) -> int:
        if isinstance(population, (int, np.integer)):
            if not 0 <= population < len(self.populations):
                raise ValueError(f"population index must be in [0, {len(self.populations) - 1}], got {population}")
            return int(population)
        try:
            return self.populations.index(population)
        except ValueError:
            raise ValueError(f"unknown population {population!r}; this run has {self.populations}") from None

    def _seed(self, seed):
        if seed is None:
            return self.seeds[0]
        if seed not in self.number:
            raise ValueError(f"seed {seed!r} not in this run; seeds: {self.seeds}")
        return seed

    def time_index(self, time) -> int:
        """Index of the output time nearest ``time`` [s or astropy Quantity; "final" for the last]."""
        if isinstance(time, str):
            if time in ("final", "end", "last"):
                return self.times.size - 1
            if time in ("initial", "first"):
                return 0
            raise ValueError(f"time must be a number [s], a Quantity or 'final', got {time!r}")
        from fits.units import to_si
        t = float(to_si(time, "s", "time"))
        i = int(np.argmin(np.abs(self.times - t)))
        gap = np.max(np.diff(self.times)) if self.times.size > 1 else max(abs(self.times[0]), 1.0)
        if abs(self.times[i] - t) > 0.5 * gap + 1e-6 * abs(t):
            raise ValueError(f"no output near t = {t / YEAR:.6g} yr: outputs span "
                             f"{self.times_yr[0]:.6g}-{self.times_yr[-1]:.6g} yr")
        return i

    def sfd(self, population, time, seed=None):
        """(diameters [m], N(>=D)) of ``population`` at the output nearest ``time``.

        Diameters are the lower edges of the bins from the smallest to the largest occupied
        one: every body of bin k has D >= edges[k], so N(>=edges[k]) = sum of bins >= k exactly.
        """
        p, i, s = self._pop(population), self.time_index(time), self._seed(seed)
        n = self.number[s][i, p]
        cum = np.cumsum(n[::-1])[::-1]
        occ = np.flatnonzero(n > 0)
        if occ.size == 0:
            return np.zeros(0), np.zeros(0)
        top = occ[-1] + 1
        return self.edges[:top].copy(), cum[:top].copy()

    def cumulative_at(self, population, time, diameters, seed=None) -> np.ndarray:
        """N(>=D) at ``diameters`` [m], log-log interpolated between bin edges (0 above the largest body)."""
        d, N = self.sfd(population, time, seed)
        D = np.atleast_1d(np.asarray(diameters, dtype=float))
        if d.size == 0:
            return np.zeros(D.shape)
        ok = N > 0
        out = np.exp(np.interp(np.log(D), np.log(d[ok]), np.log(N[ok]), right=-np.inf))
        out[D < d[0]] = N[0]
        return out

    def scatter(self, population, time, diameters=None) -> dict:
        """N(>=D) across seeds at ``diameters`` [m] (default: the run's scatter diameters):
        per-seed values and their mean, std, min, max, median and relative std."""
        D = self.scatter_diameters if diameters is None else np.atleast_1d(np.asarray(diameters, float))
        vals = np.array([self.cumulative_at(population, time, D, seed=s) for s in self.seeds])
        mean = vals.mean(axis=0)
        std = vals.std(axis=0, ddof=1) if len(self.seeds) > 1 else np.zeros(D.size)
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(mean > 0, std / mean, np.nan)
        return dict(diameters=D, values=vals, mean=mean, std=std, min=vals.min(axis=0), max=vals.max(axis=0),
                    median=np.median(vals, axis=0), relative_std=rel, seeds=list(self.seeds))

    def breakups(self, seed=None, population=None) -> np.ndarray:
        """Large breakups of one seed (structured array; see evolution.BREAKUP_DTYPE)."""
        b = self.breakups_by_seed[self._seed(seed)]
        if population is not None:
            b = b[b["target_population"] == self._pop(population)]
        return b

    def mass_flows(self, seed=None) -> dict:
        """Booked mass flows [kg] per population, cumulative at each output time."""
        return self.budget[self._seed(seed)]

    def summary(self, diameters=None) -> str:
        D = self.scatter_diameters if diameters is None else np.atleast_1d(diameters)
        lines = [f"{len(self.seeds)} seed(s) {self.seeds}; outputs {self.times_yr[0]:.4g}-{self.times_yr[-1]:.4g} yr"]
        for p in self.populations:
            sc = self.scatter(p, "final", D)
            parts = []
            for d, m, r in zip(D, sc["mean"], sc["relative_std"]):
                parts.append(f"N(>={d / 1e3:g} km) = {m:.4g}" + ("" if len(self.seeds) < 2 else f" +/- {100 * r:.1f}%"))
            lines.append(f"  {p} at {self.times_yr[-1]:.4g} yr: " + ", ".join(parts))
        st = self.stats[self.seeds[0]]
        lines.append(f"  steps {st['steps']} ({st['rejected_steps']} redone), wall {st['wall_time']:.2f} s per seed, "
                     f"worst per-step mass error {st['worst_step_mass_error']:.2g}")
        return "\n".join(lines)


# --------------------------------------------------------------------------------------------
def write_run(run: Run, path) -> Path:
    """Write ``run`` to ``path`` (HDF5) atomically."""
    import h5py
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["version"] = FORMAT_VERSION
            f.attrs["code_version"] = run.code_version
            f.attrs["created"] = _time.strftime("%Y-%m-%dT%H:%M:%S%z")
            f.attrs["fingerprint"] = run.fingerprint
            from collisional.config import _stable
            f.attrs["config_json"] = json.dumps(run.config, default=_stable)
            f.attrs["config_toml"] = run.config_toml
            g = f.create_group("grid")
            g["centers"], g["edges"] = run.centers, run.edges
            pg = f.create_group("populations")
            pg.attrs["names"] = json.dumps(run.populations)
            pg["densities"] = run.densities
            sg = f.create_group("seeds")
            for s in run.seeds:
                h = sg.create_group(str(s))
                h["times"] = run.times
                h.create_dataset("number", data=run.number[s], compression="gzip")
                h.create_dataset("mass", data=run.mass[s], compression="gzip")
                b = h.create_group("budget")
                for k in BUDGET_KEYS:
                    b[k] = run.budget[s][k]
                h.create_dataset("breakups", data=run.breakups_by_seed[s].astype(BREAKUP_DTYPE))
                h.attrs["stats"] = json.dumps(run.stats[s], default=_jsonable)
            sc = f.create_group("scatter")
            sc["diameters"] = run.scatter_diameters
            for p in run.populations:
                pgp = sc.create_group(p)
                res = [run.scatter(p, t, run.scatter_diameters) for t in run.times]
                for k in ("mean", "std", "min", "max", "median"):
                    pgp[k] = np.array([r[k] for r in res])
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _jsonable(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    return str(o)


def read_run(path) -> Run:
    """Read a run written by :func:`write_run` (or by ``breakups evolve``)."""
    from breakups.inputs import open_hdf5
    path = Path(path)
    with open_hdf5(path, "a collisional run file") as f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{path} is not a collisional run file (format {f.attrs.get('format')!r})")
        pops = json.loads(f["populations"].attrs["names"])
        seeds = sorted(int(s) for s in f["seeds"])
        number, mass, budget, brk, stats = {}, {}, {}, {}, {}
        times = None
        for s in seeds:
            h = f["seeds"][str(s)]
            times = h["times"][()]
            number[s], mass[s] = h["number"][()], h["mass"][()]
            budget[s] = {k: h["budget"][k][()] for k in h["budget"]}
            brk[s] = h["breakups"][()]
            stats[s] = json.loads(h.attrs["stats"])
        return Run(populations=pops, densities=f["populations"]["densities"][()], centers=f["grid"]["centers"][()],
                   edges=f["grid"]["edges"][()], times=times, seeds=seeds, number=number, mass=mass, budget=budget,
                   breakups_by_seed=brk, stats=stats, config=json.loads(f.attrs["config_json"]),
                   config_toml=str(f.attrs["config_toml"]), fingerprint=str(f.attrs["fingerprint"]),
                   code_version=str(f.attrs["code_version"]),
                   scatter_diameters=f["scatter"]["diameters"][()])
