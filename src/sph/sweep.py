"""A grid of impacts, one :func:`sph.pipeline.run_impact` per scene, on a process pool or Dask.

    from sph.sweep import SweepGrid, sweep
    grid = SweepGrid.from_toml("grid.toml")                # or SweepGrid.paper(n_target=10_000)
    result = sweep(grid, "grid_run", workers=2)            # or scheduler="tcp://host:8786"
    result.rows                                            # one dict per run, as in summary.csv

The output directory:

=======================  ======================================================================
``grid.toml``            the grid as read (TOML units: km, km/s, deg), code version in a comment
``summary.csv``          one row per run (:data:`COLUMNS`), rewritten atomically after every run
``runs/<name>/``         the run's directory as ``breakups impact`` writes it
                         (:mod:`sph.pipeline`), plus ``sweep.json`` (status, diagnosis, host,
                         pid, threads, code version) and ``log.txt`` (the stage messages)
=======================  ======================================================================

Each task is one impact, run by a worker in its own directory; the client only collects the
rows and writes the summary. A run is finished when its four stages are done with the grid's
configuration; a later sweep with ``resume=True`` skips finished runs, continues interrupted ones
from their checkpoints and retries failed ones. A run that raises is recorded as failed with a
one-line diagnosis (the traceback in its ``sweep.json``) and the sweep goes on.
"""
from __future__ import annotations

import datetime
import json
import math
import os
import sys
import traceback
import uuid
from dataclasses import dataclass, field
from decimal import Decimal
from pathlib import Path

import numpy as np

from breakups.atomic import atomic_path
from breakups.settings import check_keys, read_toml, to_toml
from breakups.summary import COLUMNS, read_summary, write_summary  # noqa: F401  (public here too)
from fits.cli import PAPER_D_PROJ, PAPER_PHI, PAPER_V_IMP  # the grid of Section 3 [m, m/s, deg]
from fits.units import in_range, positive

PROJECTILE_KEYS = ("d_proj", "q_ratio", "q_eff_ratio")
#: attempts at a run whose worker process dies (the local pool; Dask has its own allowed-failures)
MAX_ATTEMPTS = 3

_GRID_KEYS = ("d_pb",) + PROJECTILE_KEYS + ("v_imp", "phi")
_RUN_KEYS = ("n_target", "n_impactor", "preset", "seed", "t_handoff", "dt", "n_steps", "contact_rule",
             "collision_model")


# ---------------------------------------------------------------------------------------------
# The grid


@dataclass(frozen=True)
class SweepRun:
    """One scene of a grid: its directory name, the summary's scene columns and its configuration."""

    name: str
    scene: dict
    config: object  # sph.pipeline.ImpactConfig


@dataclass(frozen=True)
class SweepGrid:
    """The scenes of a sweep: every combination of projectile x ``v_imp`` x ``phi`` for one target.

    ``d_pb`` [m]; exactly one of ``d_proj`` [m], ``q_ratio`` (Q/Q*_D, Eq. 14) or ``q_eff_ratio``
    (Q_eff/Q*_D, Eqs. 18-20) as a sequence; ``v_imp`` [m/s]; ``phi`` [deg]; lengths and speeds
    accept astropy Quantities. The rest is ``breakups impact``'s settings, the same for every run
    (one ``seed``: every scene gets the same flaws and lattice).
    """

    v_imp: tuple
    phi: tuple
    d_pb: float = 10e3
    d_proj: tuple | None = None
    q_ratio: tuple | None = None
    q_eff_ratio: tuple | None = None
    n_target: int = 10_000
    n_impactor: int | None = None
    preset: str = "fast"
    seed: int = 0
    t_handoff: float = 10.0
    dt: float | None = None
    n_steps: int | None = None
    contact_rule: str | None = None
    collision_model: str | None = None
    _runs: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        given = [k for k in PROJECTILE_KEYS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"grid: give exactly one of d_proj, q_ratio or q_eff_ratio, got {given or 'none'}")
        object.__setattr__(self, "d_pb", float(positive(self.d_pb, "m", "d_pb")))
        for key, unit in ((given[0], "m" if given[0] == "d_proj" else ""), ("v_imp", "m/s")):
            object.__setattr__(self, key, _values(positive(getattr(self, key), unit, key), key))
        object.__setattr__(self, "phi", _values(in_range(self.phi, "deg", "phi", 0.0, 90.0, include_high=False),
                                                "phi"))
        runs = tuple(self._expand())
        if len({r.name for r in runs}) != len(runs):
            raise ValueError("grid: values closer than 6 significant digits give runs of one name")
        object.__setattr__(self, "_runs", runs)

    @property
    def projectile(self) -> str:
        """Which of d_proj, q_ratio, q_eff_ratio gives the projectiles."""
        return next(k for k in PROJECTILE_KEYS if getattr(self, k) is not None)

    def runs(self) -> list[SweepRun]:
        """The runs in grid order (projectile, then speed, then angle)."""
        return list(self._runs)

    def _expand(self):
        from fits.energy import effective_impact_energy, impact_energy, qd_star
        from sph.fragmentation.config import Scene
        from sph.cli.impact import override, scene_config

        kind = self.projectile
        tag = {"d_proj": "d", "q_ratio": "q", "q_eff_ratio": "qeff"}[kind]
        for value in getattr(self, kind):
            for v in self.v_imp:
                for phi in self.phi:
                    where = f"{kind} = {value:g}, v_imp = {v:g} m/s, phi = {phi:g} deg"
                    try:
                        scene = Scene(D_pb=self.d_pb, v_imp=v, phi=phi, n_target=self.n_target,
                                      n_impactor=self.n_impactor, **{kind: value})
                        cfg = override(scene_config(scene, t_handoff=self.t_handoff, seed=self.seed,
                                                    preset=self.preset),
                                       dt=self.dt, n_steps=self.n_steps, contact_rule=self.contact_rule,
                                       collision_model=self.collision_model)
                        rho = cfg.fragmentation.material.density
                        d = scene.projectile_diameter(rho)
                    except ValueError as exc:
                        raise ValueError(f"grid run {where}: {exc}") from None
                    qd = qd_star(self.d_pb, law=scene.qd_star_law)
                    name = f"{tag}{value / 1e3 if kind == 'd_proj' else value:.6g}_v{v / 1e3:.6g}_phi{phi:.6g}"
                    q_eff = effective_impact_energy(self.d_pb, d, v, phi, rho) / qd
                    yield SweepRun(name, {"d_pb": self.d_pb, "d_proj": d, "v_imp": v, "phi": phi,
                                          "q_ratio": float(impact_energy(self.d_pb, d, v, rho) / qd),
                                          "q_eff_ratio": float(q_eff)}, cfg)

    @classmethod
    def paper(cls, **run) -> "SweepGrid":
        """The paper's 125 scenes (Section 3: D_pb = 10 km, d = 293-1848 m, v = 3-7 km/s,
        phi = 15-75 deg; :data:`fits.cli.PAPER_D_PROJ` & co.) with ``run`` settings (n_target, seed, ...)."""
        return cls(d_pb=10e3, d_proj=PAPER_D_PROJ, v_imp=PAPER_V_IMP, phi=PAPER_PHI, **run)

    @classmethod
    def from_toml(cls, path, *, paper_grid: bool = False) -> "SweepGrid":
        """Read a grid file: ``[grid]`` (d_pb [km]; d_proj [km], q_ratio or q_eff_ratio; v_imp [km/s];
        phi [deg]) and ``[run]`` (n_target, n_impactor, preset, seed, t_handoff [s], dt [s], n_steps,
        contact_rule, collision_model). ``paper_grid``: the paper's scenes; the file then has only ``[run]``."""
        data, where = read_toml(Path(path), "a TOML grid file")
        return cls.from_dict(data, where=where, paper_grid=paper_grid)

    @classmethod
    def from_dict(cls, data: dict, *, where: str = "<grid>", paper_grid: bool = False) -> "SweepGrid":
        """The grid of a parsed grid file (:meth:`from_toml`); errors name ``where`` and the key."""
        try:
            check_keys(data, {"grid", "run"}, "the grid file")
            for table, known in (("grid", _GRID_KEYS), ("run", _RUN_KEYS)):
                check_keys(data.get(table, {}), known, f"[{table}]")
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        g, run = data.get("grid", {}), data.get("run", {})
        if paper_grid and g:
            raise ValueError(f"{where}: give either a [grid] table or --paper-grid, not both")
        if not paper_grid:
            missing = [k for k in ("v_imp", "phi") if k not in g]
            if missing:
                raise ValueError(f"{where}: [grid] needs {' and '.join(missing)}")
        kw = {}
        for key, value in g.items():
            si = _from_km if key in ("d_pb", "d_proj", "v_imp") else float  # km, km/s -> SI
            if key == "d_pb" and _is_number(value):
                kw[key] = si(value)
            elif key != "d_pb" and isinstance(value, list) and all(map(_is_number, value)):
                kw[key] = [si(x) for x in value]
            else:
                raise ValueError(f"{where}: [grid] {key} must be {'a number' if key == 'd_pb' else 'a list of numbers'}"
                                 f", got {value!r}")
        for key, value in run.items():
            kind = {"preset": "a string", "contact_rule": "a string", "collision_model": "a string",
                    "t_handoff": "a number", "dt": "a number"}.get(key, "an integer")
            ok = {"a string": isinstance(value, str), "a number": _is_number(value),
                  "an integer": _is_number(value) and isinstance(value, int)}[kind]
            if not ok:
                raise ValueError(f"{where}: [run] {key} must be {kind}, got {value!r}")
            kw[key] = value
        try:
            return cls.paper(**kw) if paper_grid else cls(**kw)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None

    def to_toml(self) -> str:
        """The grid file of this grid (TOML units: km, km/s, deg); :meth:`from_toml` reads it back."""
        import breakups

        kind = self.projectile
        km = kind == "d_proj"
        grid = {"d_pb": _to_km(self.d_pb), kind: [_to_km(x) if km else x for x in getattr(self, kind)],
                "v_imp": [_to_km(v) for v in self.v_imp], "phi": list(self.phi)}
        run = {key: getattr(self, key) for key in _RUN_KEYS}
        return to_toml({"grid": grid, "run": run},
                       f"asteroid-breakups {breakups.__version__}: sweep grid ({len(self._runs)} runs); "
                       "d_pb and d_proj in km, v_imp in km/s, phi in deg")


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _from_km(x) -> float:
    """km -> m as decimals (0.001 km is 1 m, not 1.0000000000000002): a grid file written by
    :meth:`SweepGrid.to_toml` reads back to the same floats, so a resumed sweep finds its runs."""
    return float(Decimal(repr(x)) * 1000)


def _to_km(x) -> float:
    return float(Decimal(repr(x)) / 1000)


def _values(v, name) -> tuple:
    vals = tuple(float(x) for x in np.atleast_1d(v))
    if len(set(vals)) != len(vals):
        raise ValueError(f"{name} must not repeat a value, got {list(vals)}")
    return vals


# ---------------------------------------------------------------------------------------------
# The task (runs on a worker)


def run_task(task: dict) -> dict:
    """Run (or continue) one impact in ``task["directory"]`` and return its summary row.

    ``task``: name, directory, config (the run's config.toml text), scene (the scene columns),
    threads (numba threads), token (this attempt's id, written to sweep.json). Never raises for a
    failing run: the row then says ``failed`` and why.
    """
    import time
    import warnings

    import breakups

    t0 = time.perf_counter()
    d = Path(task["directory"])
    d.mkdir(parents=True, exist_ok=True)
    info = {"name": task["name"], "token": task["token"], "status": "running", "host": os.uname().nodename,
            "pid": os.getpid(), "code_version": breakups.__version__,
            "started": datetime.datetime.now(datetime.timezone.utc).isoformat()}
    _write_json(d / "sweep.json", info)
    _limit_threads(task["threads"])
    try:
        import numba

        from sph.pipeline import ImpactConfig, run_impact

        numba.set_num_threads(min(task["threads"], numba.config.NUMBA_NUM_THREADS))
        info["threads"] = numba.get_num_threads()
        with open(d / "log.txt", "a") as log, warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            run = run_impact(ImpactConfig.from_toml(task["config"]), d, resume=True, progress=False,
                             log=lambda msg: print(msg, file=log, flush=True))
            for w in caught:
                print(f"warning: {w.category.__name__}: {w.message}", file=log, flush=True)
        row = _row(task["name"], task["scene"], run.catalog.summary(), run.timings)
    except Exception as exc:  # a failing run is recorded, the sweep goes on
        info["traceback"] = traceback.format_exc()
        row = _failed_row(task["name"], task["scene"], exc, time.perf_counter() - t0)
    info.update(status=row["status"], diagnosis=row["diagnosis"], row=row,
                finished=datetime.datetime.now(datetime.timezone.utc).isoformat())
    _write_json(d / "sweep.json", info)
    return row


def _limit_threads(threads: int) -> None:
    """NUMBA_NUM_THREADS for a worker that has not imported numba yet (later calls: set_num_threads)."""
    if "numba" not in sys.modules:
        os.environ["NUMBA_NUM_THREADS"] = str(threads)


def _row(name, scene, summary, timings) -> dict:
    return {"name": name, **scene, "m_lr": float(summary["M_lr/M_pb"]), "m_lf": float(summary["M_lf/M_pb"]),
            "q": float(summary["q"]), "n_fragments": int(summary["n_fragments"]), "status": "done",
            "wall_s": float(sum(timings.values())), "diagnosis": ""}


def _failed_row(name, scene, exc, wall_s) -> dict:
    """The summary row of a run that failed with ``exc`` (its diagnosis on one line)."""
    why = " ".join(f"{type(exc).__name__}: {exc}".split())
    return {"name": name, **scene, "m_lr": math.nan, "m_lf": math.nan, "q": math.nan, "n_fragments": 0,
            "status": "failed", "wall_s": float(wall_s), "diagnosis": why}


def _write_json(path: Path, data: dict) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=1))


# ---------------------------------------------------------------------------------------------
# The client


@dataclass
class SweepResult:
    """What :func:`sweep` returns: the output directory and the summary rows in grid order."""

    directory: Path
    rows: list
    skipped: int  # runs found finished and not run again

    def count(self, status: str) -> int:
        return sum(r["status"] == status for r in self.rows)


def sweep(grid, out, *, workers: int | None = None, scheduler=None, resume: bool = False,
          progress: bool = True) -> SweepResult:
    """Run the grid (a :class:`SweepGrid` or a grid file) in ``out`` (module docstring).

    ``workers``: processes of the local pool (default one per core; numba threads per run =
    cores // workers). ``scheduler``: a dask.distributed address or ``Client`` instead of the pool.
    ``resume``: continue the sweep already in ``out`` (without it, ``out/runs`` must be empty).
    ``progress``: a progress bar on stderr (done, running, failed, ETA; silent off a terminal).
    """
    import breakups

    grid = grid if isinstance(grid, SweepGrid) else SweepGrid.from_toml(grid)
    if workers is not None and scheduler is not None:
        raise ValueError("give workers (the local pool) or scheduler (Dask), not both")
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"output directory {out} exists and is not a directory")
    runs_dir = out / "runs"
    if not resume and runs_dir.is_dir() and any(runs_dir.iterdir()):
        raise ValueError(f"{runs_dir} already holds runs; pass --resume (resume=True) to continue that sweep, "
                         "or choose another output directory")
    runs = grid.runs()
    with atomic_path(out / "grid.toml") as tmp:
        tmp.write_text(grid.to_toml())
    rows = {r.name: _finished(r, runs_dir / r.name) for r in runs}
    skipped = sum(row is not None for row in rows.values())
    for r in runs:
        rows[r.name] = rows[r.name] or {"name": r.name, **r.scene, "m_lr": math.nan, "m_lf": math.nan,
                                        "q": math.nan, "n_fragments": 0, "status": "pending", "wall_s": math.nan,
                                        "diagnosis": ""}
    header = [f"# asteroid-breakups {breakups.__version__}: sweep summary, grid {out / 'grid.toml'} "
              f"(seed {grid.seed}, n_target {grid.n_target}, preset {grid.preset})",
              "# units: SI (m, m/s, s), phi in deg; m_lr, m_lf: fractions of the parent body's mass M_pb; "
              "q: slope of N(>D) (Eq. 15)"]
    write_summary(out / "summary.csv", [rows[r.name] for r in runs], header)
    todo = [r for r in runs if rows[r.name]["status"] != "done"]
    if todo:
        engine = _DaskCluster(scheduler) if scheduler is not None else _LocalPool(workers)
        tasks = [{"name": r.name, "directory": str(runs_dir / r.name), "config": r.config.to_toml(),
                  "scene": r.scene} for r in todo]
        from tqdm import tqdm

        with tqdm(total=len(runs), initial=skipped, unit="run", desc="sweep", disable=None if progress else True,
                  file=sys.stderr) as bar:
            done = failed = 0
            bar.set_postfix_str(f"done {skipped}, running {min(engine.slots, len(todo))}, failed 0")
            for k, row in enumerate(engine.run(tasks), 1):
                rows[row["name"]] = row
                done, failed = done + (row["status"] == "done"), failed + (row["status"] != "done")
                write_summary(out / "summary.csv", [rows[r.name] for r in runs], header)
                bar.update(1)
                bar.set_postfix_str(f"done {skipped + done}, running {min(engine.slots, len(todo) - k)}, "
                                    f"failed {failed}")
    return SweepResult(out, [rows[r.name] for r in runs], skipped)


def _finished(run: SweepRun, d: Path) -> dict | None:
    """The row of a run already finished in ``d`` with this configuration, else None."""
    from sph.pipeline import STAGES, ImpactConfig

    try:
        status = json.loads((d / "run.json").read_text())
        if not all(status["stages"].get(s) for s in STAGES) or not (d / "catalog.h5").is_file():
            return None
        if ImpactConfig.from_toml(d / "config.toml").to_dict() != run.config.to_dict():
            return None  # the task says why (cannot resume a different configuration)
    except (OSError, ValueError, KeyError):
        return None
    from sph.catalog.fragments import read_catalog

    return _row(run.name, run.scene, read_catalog(d / "catalog.h5").summary(), status["timings"])


# ---------------------------------------------------------------------------------------------
# Engines: .slots (runs at a time) and .run(tasks) -> rows as they finish


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _init_worker(threads: int) -> None:
    _limit_threads(threads)


class _LocalPool:
    """Spawned worker processes (concurrent.futures); a run whose worker dies is tried again in a
    new pool, up to :data:`MAX_ATTEMPTS` times, and then recorded as failed."""

    def __init__(self, workers):
        self.slots = workers or _cores()
        self.threads = max(1, _cores() // self.slots)

    def run(self, tasks):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed
        from concurrent.futures.process import BrokenProcessPool

        attempts = {}
        pending = list(tasks)
        while pending:
            with ProcessPoolExecutor(max_workers=min(self.slots, len(pending)), initializer=_init_worker,
                                     initargs=(self.threads,), mp_context=multiprocessing.get_context("spawn")) as pool:
                futures = {}
                for t in pending:
                    t = dict(t, threads=self.threads, token=uuid.uuid4().hex)
                    futures[pool.submit(run_task, t)] = t
                pending = []
                for fut in as_completed(futures):
                    t = futures[fut]
                    try:
                        yield fut.result()
                    except BrokenProcessPool:
                        if not _was_running(t):
                            pending.append(t)
                            continue
                        attempts[t["name"]] = attempts.get(t["name"], 0) + 1
                        if attempts[t["name"]] < MAX_ATTEMPTS:
                            pending.append(t)
                        else:
                            yield _failed_row(t["name"], t["scene"], RuntimeError(
                                f"the worker process died {MAX_ATTEMPTS} times running it"), math.nan)


def _was_running(task) -> bool:
    """Whether this attempt of ``task`` had started (its token in sweep.json, not finished)."""
    try:
        info = json.loads((Path(task["directory"]) / "sweep.json").read_text())
    except (OSError, ValueError):
        return False
    return info.get("token") == task["token"] and info.get("status") == "running"


class _DaskCluster:
    """The tasks on a dask.distributed cluster; a worker that dies has its run rescheduled by
    the scheduler (which gives up after its allowed-failures and the run is recorded failed)."""

    def __init__(self, scheduler):
        try:
            import distributed
        except ImportError:
            raise ValueError("--scheduler needs dask.distributed: pip install -e '.[distributed]'") from None
        self.distributed = distributed
        try:
            self.client = scheduler if isinstance(scheduler, distributed.Client) else distributed.Client(scheduler)
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        self.own = self.client is not scheduler
        self.client.wait_for_workers(1)
        workers = self.client.scheduler_info(n_workers=-1)["workers"]
        cores = self.client.run(_cores)
        slots = {}
        for addr, w in workers.items():
            slots[w["host"]] = slots.get(w["host"], 0) + w["nthreads"]
        self.slots = sum(w["nthreads"] for w in workers.values())
        self.threads = min(max(1, cores[a] // slots[w["host"]]) for a, w in workers.items() if a in cores)

    def run(self, tasks):
        try:
            futures = {}
            for t in tasks:
                t = dict(t, threads=self.threads, token=uuid.uuid4().hex)
                futures[self.client.submit(run_task, t, key=f"impact-{t['name']}-{t['token']}", pure=False)] = t
            for fut in self.distributed.as_completed(futures):
                t = futures[fut]
                try:
                    yield fut.result()
                except Exception as exc:  # KilledWorker & co.: the infrastructure gave up on the run
                    yield _failed_row(t["name"], t["scene"], exc, math.nan)
        finally:
            if self.own:
                self.client.close()
