"""``collisional.evolve``: run a configured collisional model for one or more seeds.

Each finished seed is written to the output file at once (atomically), so an interrupted
multi-seed run loses at most the seed in progress; run again with the same config and the
finished seeds are read back instead of recomputed (``resume=True``, the default), provided
the file was made from the same physical inputs (its fingerprint matches).

``jobs`` > 1 runs the seeds in that many worker processes (each builds the run's static pair
table once); a seed's result depends only on its seed, so the run does not depend on ``jobs``.
"""
from __future__ import annotations

import os
from pathlib import Path

from breakups.inputs import check_overwritable
from collisional.config import RunConfig, load_config
from collisional.evolution import YEAR, Engine, ModelSpec
from collisional.io import FORMAT as RUN_FORMAT
from collisional.io import Run, read_run, write_run


def evolve(config, *, seeds=None, output=None, progress: bool = False, resume: bool = True,
           base_dir=None, jobs: int = 1) -> Run:
    """Evolve the populations of ``config`` and return the :class:`collisional.io.Run`.

    ``config``: path to a TOML file, a dict of the same structure (paths relative to
    ``base_dir``, default the working directory), a :class:`~collisional.config.RunConfig`,
    or a :class:`~collisional.evolution.ModelSpec` (then ``seeds`` defaults to [1] and nothing
    is written unless ``output`` is given). ``seeds`` overrides the config's seeds; ``output``
    overrides its output file (``False`` writes nothing). ``progress`` draws a progress line
    (with ``jobs`` > 1: a line per finished seed). ``jobs``: worker processes for the seeds (1:
    this process; 0: one per core). The workers are spawned and import the main module: in a
    script, call ``evolve(..., jobs=N)`` under ``if __name__ == "__main__":``.
    """
    if not (isinstance(jobs, int) and jobs >= 0):
        raise ValueError(f"jobs must be an integer >= 0, got {jobs!r}")
    toml_text = ""
    if isinstance(config, (str, Path)):
        toml_text = Path(config).read_text() if Path(config).is_file() else ""
    cfg = _as_run_config(config, base_dir)
    if seeds is not None:
        seeds = [seeds] if isinstance(seeds, int) else list(seeds)
        if not seeds or not all(isinstance(s, int) and s >= 0 for s in seeds) or len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds must be distinct integers >= 0, got {seeds!r}")
        cfg.seeds = seeds
    out_path = cfg.output if output is None else (None if output is False else Path(output))

    if out_path is not None:
        check_overwritable(out_path, RUN_FORMAT, "a collisional run file")
    done = {}
    if out_path is not None and out_path.exists() and resume:
        old = read_run(out_path)
        if old.fingerprint != cfg.fingerprint:
            raise ValueError(f"{out_path} exists and was made from different inputs (fingerprint {old.fingerprint} "
                             f"!= {cfg.fingerprint}); remove it, choose another output, or pass resume=False")
        done = {s: old for s in old.seeds if s in cfg.seeds}

    todo = [s for s in cfg.seeds if s not in done]
    jobs = min(jobs or (os.cpu_count() or 1), max(len(todo), 1))
    finished = {s: _seed_result(done[s], s) for s in done}

    def store(res):
        finished[res.seed] = res
        if out_path is not None:
            ordered = [finished[s] for s in cfg.seeds if s in finished]
            write_run(Run.from_results(ordered, cfg, config_toml=toml_text), out_path)

    if jobs > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed
        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=_init_worker, initargs=(cfg.spec,)) as pool:
            futures = [pool.submit(_run_worker, s) for s in todo]
            for k, fut in enumerate(as_completed(futures), 1):
                res = fut.result()
                store(res)
                if progress:
                    print(f"evolve: seed {res.seed} done ({k}/{len(todo)}, {res.stats['steps']} steps)", flush=True)
    elif todo:
        engine = Engine(cfg.spec)
        for seed in todo:
            bar = None
            if progress:
                from breakups.progress import Progress
                spec = cfg.spec
                bar = Progress(total=(spec.t_end - spec.t_start) / YEAR, label=f"evolve seed {seed}", unit="yr",
                               count="steps")
                cb = (lambda t, info, _b=bar, _t0=spec.t_start: _b.update((t - _t0) / YEAR, info))
            else:
                cb = None
            try:
                res = engine.run(seed, progress=cb)
            finally:
                if bar is not None:
                    bar.close()
            store(res)
    results = [finished[s] for s in cfg.seeds]
    run = Run.from_results(results, cfg, config_toml=toml_text)
    if out_path is not None:
        write_run(run, out_path)
    return run


_WORKER_ENGINE = None


def _init_worker(spec):
    global _WORKER_ENGINE
    _WORKER_ENGINE = Engine(spec)


def _run_worker(seed):
    return _WORKER_ENGINE.run(seed)


def _as_run_config(config, base_dir) -> RunConfig:
    if isinstance(config, RunConfig):
        return config
    if isinstance(config, ModelSpec):
        import hashlib

        import numpy as np
        config.validate()
        h = hashlib.sha256()
        for p in config.populations:
            h.update(p.name.encode()), h.update(p.number.tobytes()), h.update(p.mass.tobytes())
            h.update(repr(p.qstar).encode()), h.update(str(p.density).encode())
        for a in (config.grid.centers, config.p_i, config.v_imp, config.output_times):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr((config.t_start, config.t_end, config.numerics, config.tail, config.fragmentation.name,
                       config.small_slope)).encode())
        return RunConfig(config, [1], None, np.array([1e3, 1e4, 1e5]),
                         {"model": "ModelSpec given in Python", "digest": h.hexdigest()}, Path.cwd())
    return load_config(config, base_dir=base_dir)


def _seed_result(run: Run, seed: int):
    from collisional.evolution import SeedResult
    return SeedResult(seed, run.times, run.number[seed], run.mass[seed], run.budget[seed],
                      run.breakups_by_seed[seed], run.stats[seed])
