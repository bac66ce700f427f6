"""One impact from start to catalog: fragment -> hand-off -> reaccumulate -> catalog.

    from sph.pipeline import ImpactConfig, run_impact
    run = run_impact(ImpactConfig(), "runs/default")      # or resume=True after a kill
    print(run.catalog.summary())

Each stage writes its product into the run directory and a later run with ``resume=True``
reuses it, so a killed run continues from the last finished stage (and, inside the SPH and
N-body stages, from their own checkpoints):

==============================  =================================================================
``config.toml``                 the effective configuration (compared on resume)
``run.json``                    stages done, wall time per stage, seed, code version
``impact.h5``                   SPH state at t_handoff (:mod:`sph.fragmentation.snapshots`); next to it the
                                solver's checkpoint and ``impact_snapshots/`` (output times)
``handoff.h5``                  spheres after contact merging, vapour, hand-off conditions
``reaccumulation.checkpoint.h5``  N-body checkpoint (:class:`sph.reaccumulation.nbody.Reaccumulation`)
``reaccumulation.h5``           N-body result: bodies, escaped table, merge log, history
``catalog.h5``                  the fragment catalog (docs/catalog.md), read by
                                :func:`sph.read_catalog`
``catalog_{sfd,speeds,angles}.png``  plots of the SFD, speed histogram, angular distribution
==============================  =================================================================

The fragmentation stage calls :func:`sph.fragmentation.runner.run`. A run can also start from a
given SPH state (``run_impact(config, dir, state=...)``, e.g. a snapshot of another run or a
synthetic state of :mod:`sph.synthetic`); the fragmentation stage is then recorded as given.
"""
from __future__ import annotations

import datetime
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from breakups.settings import Settings, table

from sph.catalog.fragments import CatalogSettings
from sph.handoff import HandoffSettings
from sph.reaccumulation.nbody import ReaccumulationSettings

STAGES = ("fragment", "handoff", "reaccumulate", "catalog")


# ---------------------------------------------------------------------------------------------
# Configuration


@dataclass(frozen=True)
class ImpactConfig(Settings):
    """Everything that defines an impact run: the fragmentation configuration
    (:class:`sph.fragmentation.config.FragmentationConfig`; None for a run from a given state) and the
    settings of the hand-off, the reaccumulation and the catalog.

    The contact rule of the hand-off is the one the reaccumulation uses (they must agree).
    In TOML the fragmentation tables (``[scene]``, ``[material]``, ...) sit beside ``[handoff]``,
    ``[reaccumulation]`` and ``[catalog]``.
    """

    fragmentation: object | None = None
    handoff: HandoffSettings = table(HandoffSettings)
    reaccumulation: ReaccumulationSettings = table(ReaccumulationSettings)
    catalog: CatalogSettings = table(CatalogSettings)

    HEADER: ClassVar[str] = "asteroid-breakups: impact run configuration (SI units, angles in deg)"
    #: The tables of the stages after the fragmentation.
    STAGE_TABLES: ClassVar[tuple] = ("handoff", "reaccumulation", "catalog")

    def _check(self):
        if self.fragmentation is not None:
            from sph.fragmentation.config import FragmentationConfig

            if not isinstance(self.fragmentation, FragmentationConfig):
                raise ValueError("fragmentation must be a sph.fragmentation.config.FragmentationConfig or None")
        if self.handoff.contact_rule != self.reaccumulation.contact_rule:
            raise ValueError(f"the hand-off and the reaccumulation must use one contact rule, got "
                             f"{self.handoff.contact_rule!r} and {self.reaccumulation.contact_rule!r}")

    @property
    def seed(self) -> int:
        return int(self.fragmentation.seed) if self.fragmentation is not None else -1

    def to_dict(self) -> dict:
        d = self.fragmentation.to_dict() if self.fragmentation is not None else {}
        d["handoff"] = self.handoff.to_dict()
        d["reaccumulation"] = self.reaccumulation.to_dict()
        d["catalog"] = self.catalog.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "ImpactConfig":
        d = dict(d)
        mine = {k: d.pop(k) for k in cls.STAGE_TABLES if k in d}
        frag = None
        if d:
            from sph.fragmentation.config import FragmentationConfig

            frag = FragmentationConfig.from_dict(d)
        return cls(fragmentation=frag, handoff=HandoffSettings.from_dict(mine.get("handoff", {})),
                   reaccumulation=ReaccumulationSettings.from_dict(mine.get("reaccumulation", {})),
                   catalog=CatalogSettings.from_dict(mine.get("catalog", {})))


def paper_reaccumulation(**changes) -> ReaccumulationSettings:
    """The paper's reaccumulation: dt = 5 s, 50,000 steps, no shortcut."""
    return ReaccumulationSettings(**changes)


def fast_reaccumulation(**changes) -> ReaccumulationSettings:
    """The validated cheaper reaccumulation (docs/performance.md, "sph: hand-off and
    reaccumulation"): the step grows once the cloud has expanded, the run stops when merging
    has ceased, unbound outgoing bodies leave at a closer cut-off."""
    base = dict(dt_max=50.0, dt_growth_time=1000.0, quiet_time=50_000.0, cutoff_factor=10.0)
    base.update(changes)
    return ReaccumulationSettings(**base)


# ---------------------------------------------------------------------------------------------
# The run


@dataclass
class ImpactRun:
    """What :func:`run_impact` returns: the catalog, the stage products and the wall times."""

    directory: Path
    config: ImpactConfig
    catalog: object
    timings: dict
    handoff: object
    reaccumulation: object
    plots: list

    def summary(self) -> str:
        s = self.catalog.summary()
        lines = [f"fragments: {s['n_fragments']}  (largest remnant "
                 f"{'exists' if s['largest_remnant_exists'] else 'does not exist'})",
                 f"M_lr/M_pb = {s['M_lr/M_pb']:.4g}   M_lf/M_pb = {s['M_lf/M_pb']:.4g}   "
                 f"q = {s['q']:.3g}",
                 "wall time per stage: " + ", ".join(f"{k} {v:.1f} s" for k, v in self.timings.items()),
                 f"catalog: {self.directory / 'catalog.h5'}"]
        return "\n".join(lines)


class _Status:
    """run.json: which stages are done and how long each took (written atomically)."""

    def __init__(self, path: Path, config: ImpactConfig, resume: bool):
        import breakups

        self.path = path
        if resume and path.exists():
            self.data = json.loads(path.read_text())
        else:
            self.data = {"stages": {}, "timings": {}, "seed": config.seed, "code_version": breakups.__version__,
                         "created": datetime.datetime.now(datetime.timezone.utc).isoformat()}
        self.save()

    def done(self, stage) -> bool:
        return bool(self.data["stages"].get(stage))

    def finish(self, stage, seconds, **info):
        self.data["stages"][stage] = True
        self.data["timings"][stage] = self.data["timings"].get(stage, 0.0) + seconds
        self.data.setdefault("info", {})[stage] = info
        self.save()

    def save(self):
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(json.dumps(self.data, indent=1))
        os.replace(tmp, self.path)


def _latest_snapshot_before(folder: Path, t: float):
    from sph.fragmentation.snapshots import read_snapshot

    if not folder.is_dir():
        return None
    best = None
    for p in sorted(folder.glob("t_*s.h5")):
        snap = read_snapshot(p, groups=False)
        if snap.time < t * (1 - 1e-9) and (best is None or snap.time > best.t):
            best = snap.state
    return best


def run_impact(config: ImpactConfig, directory, *, resume: bool = False, progress: bool = True,
               state=None, previous=None, log=None) -> ImpactRun:
    """Run (or resume) the four stages of one impact in ``directory`` (module docstring).

    ``state``: start from this SPH state instead of running the fragmentation (``previous``:
    an earlier state of the same run, for the damage condition of the hand-off).
    ``progress``: progress lines on stderr; ``log``: where stage messages go (default stderr).
    """
    from sph.catalog.fragments import build_catalog, read_catalog
    from sph.handoff import handoff, read_handoff, write_handoff
    from sph.reaccumulation.nbody import Reaccumulation, ReaccumulationResult
    from sph.fragmentation.snapshots import read_snapshot, write_snapshot

    say = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    d = Path(directory)
    if d.exists() and not d.is_dir():
        raise ValueError(f"output directory {d} exists and is not a directory")
    if state is None and config.fragmentation is None and not (resume and (d / "impact.h5").exists()):
        raise ValueError("the configuration has no fragmentation stage ([scene] etc.) and no SPH state is "
                         "given (--from-state)")
    d.mkdir(parents=True, exist_ok=True)
    cfg_path = d / "config.toml"
    if resume and cfg_path.exists():
        stored = ImpactConfig.from_toml(cfg_path)
        if stored.to_dict() != config.to_dict():
            raise ValueError(f"cannot resume in {d}: it holds a run of a different configuration "
                             f"(see {cfg_path}); use another directory or the same configuration")
    else:
        config.write_toml(cfg_path)
    status = _Status(d / "run.json", config, resume)
    if not resume:  # a fresh run: old products must not be mistaken for this run's
        for name in ("impact.h5", "impact.checkpoint.h5", "handoff.h5", "reaccumulation.checkpoint.h5",
                     "reaccumulation.h5", "catalog.h5"):
            if (d / name).exists():
                (d / name).unlink()
        for old in (d / "impact_snapshots").glob("t_*s.h5"):
            old.unlink()

    # 1. fragmentation
    impact = d / "impact.h5"
    if status.done("fragment") and impact.exists():
        say(f"[1/4] fragment: reusing {impact}")
        state = read_snapshot(impact, groups=False).state
    else:
        t0 = time.perf_counter()
        if state is not None:
            say(f"[1/4] fragment: given state of {state.n} particles at t = {state.t:g} s")
            write_snapshot(impact, state, None, seed=config.seed, attrs={"source": "given"})
            status.finish("fragment", time.perf_counter() - t0, source="given")
        else:
            if config.fragmentation is None:
                raise ValueError("no fragmentation configuration and no SPH state given")
            from sph.fragmentation.runner import run as run_fragmentation

            sc = config.fragmentation.scene
            say(f"[1/4] fragment: SPH, N_target = {sc.n_target}, to t = {config.fragmentation.t_handoff:g} s")
            state = run_fragmentation(config.fragmentation, progress=progress, snapshot_path=impact, resume=resume)
            status.finish("fragment", time.perf_counter() - t0, source="sph")
    if previous is None and config.fragmentation is not None:
        previous = _latest_snapshot_before(d / "impact_snapshots", state.t)

    # 2. hand-off
    hpath = d / "handoff.h5"
    if status.done("handoff") and hpath.exists():
        say(f"[2/4] hand-off: reusing {hpath}")
        ho = read_handoff(hpath)
    else:
        t0 = time.perf_counter()
        kw = {}
        if config.fragmentation is not None:
            kw = {"D_pb": config.fragmentation.scene.D_pb,
                  "sound_speed": config.fragmentation.material.longitudinal_sound_speed}
        ho = handoff(state, config.handoff, previous=previous, G=config.reaccumulation.G, **kw)
        write_handoff(hpath, ho, config.handoff)
        status.finish("handoff", time.perf_counter() - t0, n_bodies=len(ho.bodies), n_spheres=ho.n_spheres)
        say("[2/4] " + ho.summary().replace("\n", "\n      "))

    # 3. reaccumulation
    rpath = d / "reaccumulation.h5"
    ckpt = d / "reaccumulation.checkpoint.h5"
    if status.done("reaccumulate") and rpath.exists():
        import h5py

        say(f"[3/4] reaccumulate: reusing {rpath}")
        with h5py.File(rpath, "r") as f:
            re = ReaccumulationResult.read(f)
    else:
        t0 = time.perf_counter()
        if resume and ckpt.exists():
            say(f"[3/4] reaccumulate: resuming from {ckpt}")
            runner = Reaccumulation.resume(ckpt, config.reaccumulation, progress=progress)
        else:
            s = config.reaccumulation
            say(f"[3/4] reaccumulate: {len(ho.bodies)} bodies, dt = {s.dt:g} s, {s.n_steps} steps")
            runner = Reaccumulation(ho.bodies, s, checkpoint=ckpt, progress=progress)
        re = runner.run()
        _write_h5(rpath, re.write)
        status.finish("reaccumulate", time.perf_counter() - t0, stop_reason=re.stop_reason, steps=re.steps)
        say(f"      {re.stop_reason} at t = {re.t_end:g} s after {re.steps} steps: {len(re.bodies)} bodies left, "
            f"{re.escaped['id'].size} escaped, {re.merges['t'].size} mergers")

    # 4. catalog
    cpath = d / "catalog.h5"
    t0 = time.perf_counter()
    if status.done("catalog") and cpath.exists():
        say(f"[4/4] catalog: reusing {cpath}")
        cat = read_catalog(cpath)
    else:
        meta = {"seed": config.seed, "code_version": status.data["code_version"],
                "created": status.data["created"], "timings": dict(status.data["timings"])}
        cat = build_catalog(state, ho, re, config.catalog, config=config.to_dict(), meta=meta)
        cat.write(cpath)  # written once more below with its own wall time
    plots = cat.plot_all(d / "catalog")
    if not status.done("catalog"):
        status.finish("catalog", time.perf_counter() - t0, n_fragments=cat.n_fragments)
        cat.meta["timings"] = dict(status.data["timings"])
        cat.write(cpath)
    say(f"[4/4] catalog: {cat.n_fragments} fragments -> {cpath}")
    return ImpactRun(d, config, cat, dict(status.data["timings"]), ho, re, plots)


def _write_h5(path: Path, writer) -> None:
    import h5py

    tmp = path.with_name(path.name + ".tmp")
    with h5py.File(tmp, "w") as f:
        writer(f)
    os.replace(tmp, path)
