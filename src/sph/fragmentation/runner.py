r"""The fragmentation phase of one impact: set-up, run to t_handoff, snapshots, resume.

    from sph.fragmentation.config import FragmentationConfig, Scene
    from sph.fragmentation.runner import run
    state = run(FragmentationConfig(scene=Scene(d_proj=1e3, n_target=10_000)),
                snapshot_path="impact.h5")

Set-up (:func:`prepare`): the target and impactor of the scene as HCP lattice
spheres (:func:`sph.fragmentation.initial.impact_scene`; with ``Scene.lattice = "random"`` each lattice
turned by a rotation drawn from the seed), Weibull flaws drawn per body with the
configuration's seed (target first, then impactor, each with its own volume; Benz
& Asphaug 1994), everything at rho0, u = 0, S = 0, D = 0.

Files (when ``snapshot_path`` is given, e.g. ``impact.h5``):

* ``impact.h5``: the state at t_handoff, with the per-step diagnostics;
* ``impact_snapshots/t_<time>s.h5``: the state at each of ``config.output_times``;
* ``impact.checkpoint.h5``: the solver state, rewritten every
  ``config.checkpoint_interval`` seconds of wall time and when a run stops on an
  error (then it holds the last good state; a state broken between steps is not
  written, the previous checkpoint stays); ``resume=True`` continues from it.
  It is removed when the run completes.

All files carry the full configuration (TOML), the seed and ``breakups.__version__``.
"""
from __future__ import annotations

import math
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from breakups.inputs import check_overwritable

from sph.fragmentation.config import PAPER_IMPACTOR_PARTICLES, FragmentationConfig
from sph.fragmentation.integrator import CRITERION_NAMES, SimulationError, Solver
from sph.fragmentation.snapshots import FORMAT as SNAPSHOT_FORMAT
from sph.fragmentation.snapshots import read_snapshot, write_snapshot
from sph.fragmentation.state import IMPACTOR, TARGET, ParticleState


def _flaws_for(state: ParticleState, config: FragmentationConfig, d_proj: float):
    """Weibull flaws of every particle, drawn per body (target, impactor) from the seed."""
    from sph.fragmentation.damage import Flaws, sample_flaws

    mat = config.material
    rng = np.random.default_rng(config.seed)
    parts = []
    for body, diameter in ((TARGET, config.scene.D_pb), (IMPACTOR, d_proj)):
        idx = np.flatnonzero(state.body == body)
        volume = math.pi / 6.0 * diameter ** 3
        parts.append((idx, sample_flaws(int(idx.size), volume, mat.weibull_k, mat.weibull_m, rng)))
    counts = np.zeros(state.n, dtype=np.int64)
    for idx, fl in parts:
        counts[idx] = fl.count
    offsets = np.zeros(state.n + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    thresholds = np.empty(offsets[-1])
    for idx, fl in parts:
        if idx.size and idx[-1] - idx[0] + 1 == idx.size:  # a contiguous body: one slice
            start = offsets[idx[0]]
            thresholds[start:start + fl.total] = fl.thresholds
        else:
            for k, i in enumerate(idx):
                thresholds[offsets[i]:offsets[i + 1]] = fl.thresholds[fl.offsets[k]:fl.offsets[k + 1]]
    return Flaws(offsets=offsets, thresholds=thresholds, count=counts,
                 volume=math.pi / 6.0 * config.scene.D_pb ** 3, k=mat.weibull_k, m=mat.weibull_m)


def prepare(config: FragmentationConfig):
    """``(state, flaws, d_proj)`` of the scene at t = 0 (module docstring)."""
    from sph.fragmentation.initial import impact_scene, lattice_rotations

    sc = config.scene
    d_proj = sc.projectile_diameter(config.material.density)
    rotations = lattice_rotations(config.seed) if sc.lattice == "random" else None
    state = impact_scene(sc.D_pb, d_proj, sc.v_imp, sc.phi, sc.n_target, sc.n_impactor,
                         config.material.density, config.numerics.eta, sc.impactor_min_particles,
                         rotations=rotations, placement=sc.placement)
    n_imp = int(np.count_nonzero(state.body == IMPACTOR))
    if n_imp < PAPER_IMPACTOR_PARTICLES:
        warnings.warn(f"scene: the projectile (d = {d_proj:g} m) has only {n_imp} particles, fewer than the paper's "
                      f"{PAPER_IMPACTOR_PARTICLES} (scene.n_impactor, scene.impactor_min_particles): its results "
                      "depend on that count (docs/performance.md, 'sph: a tiny projectile')", stacklevel=2)
    flaws = _flaws_for(state, config, d_proj) if config.physics.fracture else None
    return state, flaws, d_proj


@dataclass
class Paths:
    final: Path
    checkpoint: Path
    snapshots: Path

    @classmethod
    def of(cls, path) -> "Paths":
        path = Path(path)
        stem = path.stem if path.suffix else path.name
        return cls(final=path, checkpoint=path.with_name(f"{stem}.checkpoint.h5"),
                   snapshots=path.with_name(f"{stem}_snapshots"))

    def snapshot(self, t: float) -> Path:
        return self.snapshots / f"t_{t:011.6f}s.h5"


class FragmentationRun:
    """One fragmentation run: the solver, its files and its progress report."""

    def __init__(self, config: FragmentationConfig, snapshot_path=None, resume: bool = False,
                 accelerations=()):
        if not isinstance(config, FragmentationConfig):
            raise ValueError(f"config must be a FragmentationConfig, got {type(config).__name__}")
        if resume and snapshot_path is None:
            raise ValueError("resume=True needs snapshot_path (where the checkpoint is)")
        self.config = config
        self.paths = Paths.of(snapshot_path) if snapshot_path is not None else None
        if self.paths is not None:
            for path in (self.paths.final, self.paths.checkpoint):
                check_overwritable(path, SNAPSHOT_FORMAT, "an SPH snapshot")
        self.wall = 0.0
        self.pairs = 0
        self.steps_run = 0
        self.resumed_from = None
        self.solver = None
        self.accelerations = list(accelerations)
        self.finished = False
        if resume:
            self._resume()
        if self.solver is None:
            state, flaws, self.d_proj = prepare(config)
            self.solver = Solver(state, config.material, config.physics, config.numerics,
                                 flaws=flaws, accelerations=self.accelerations)

    # -------------------------------------------------------------- resume
    def _resume(self):
        cfg = self.config
        p = self.paths
        for candidate in (p.checkpoint, p.final):
            if not candidate.is_file():
                continue
            snap = read_snapshot(candidate)
            stored = snap.config
            if stored is None or stored.to_dict() != cfg.to_dict():
                raise ValueError(f"cannot resume from {candidate}: it was written with a different "
                                 "configuration (compare its 'config' attribute)")
            if snap.checkpoint is None:
                continue
            self.solver = Solver.restore(snap.checkpoint, cfg.material, cfg.physics, cfg.numerics,
                                         accelerations=self.accelerations)
            self.d_proj = float(snap.attrs.get("d_proj", cfg.scene.projectile_diameter(cfg.material.density)))
            self.resumed_from = candidate
            return

    # -------------------------------------------------------------- files
    def _attrs(self):
        return {"d_proj": self.d_proj, "t_handoff": self.config.t_handoff}

    def write_checkpoint(self) -> Path | None:
        if self.paths is None:
            return None
        s = self.solver
        return write_snapshot(self.paths.checkpoint, s.state(), self.config,
                              diagnostics=s.history, checkpoint=s.checkpoint_data(),
                              attrs=self._attrs())

    def _write_output(self, t):
        if self.paths is not None:
            write_snapshot(self.paths.snapshot(t), self.solver.state(), self.config,
                           attrs=self._attrs())

    # -------------------------------------------------------------- running
    def run(self, progress: bool = True, max_steps: int | None = None,
            max_wall: float | None = None) -> ParticleState:
        """Advance to t_handoff, or stop early after ``max_steps`` steps or ``max_wall``
        seconds of this session (then a checkpoint is written and ``finished`` stays
        False); returns the current state."""
        cfg = self.config
        s = self.solver
        t_end = cfg.t_handoff
        outputs = [t for t in cfg.output_times if t > s.t * (1 + 1e-12) and t < t_end]
        last_ckpt = time.perf_counter()
        start = time.perf_counter()
        bar = None
        if progress:
            from breakups.progress import Progress

            bar = Progress(total=t_end, label="sph", unit="s", start=s.t, count="steps")

        def on_step(solver, info):
            nonlocal last_ckpt
            self.steps_run += 1
            self.pairs += solver.pair_count
            now = time.perf_counter()
            if bar is not None:
                bar.update(solver.t, info=f"dt {info.dt:.2e} s ({info.criterion})")
            if any(abs(solver.t - t) <= 1e-9 * max(t, 1.0) for t in outputs):
                self._write_output(solver.t)
            if self.paths is not None and now - last_ckpt > cfg.checkpoint_interval:
                self.write_checkpoint()
                last_ckpt = now
            return ((max_steps is not None and self.steps_run >= max_steps)
                    or (max_wall is not None and now - start >= max_wall))

        try:
            if s.t < t_end * (1 - 1e-12):
                s.run(t_end, on_step, stop_times=outputs)
        except SimulationError as exc:
            if bar is not None:
                bar.close()
            bad = s.first_bad()
            if bad is None:
                where = self.write_checkpoint()
                note = f"; last good state written to {where}" if where is not None else ""
            elif self.paths is not None:    # never overwrite a good checkpoint with a broken state
                kept = self.paths.checkpoint
                note = (f"; the current state is broken ({bad[0]} of particle {bad[1]}): "
                        + (f"{kept} keeps the last checkpoint" if kept.is_file() else "no checkpoint written"))
            else:
                note = ""
            raise SimulationError(str(exc) + note, t=exc.t, particle=exc.particle,
                                  quantity=exc.quantity, criterion=exc.criterion) from None
        except KeyboardInterrupt:
            self.write_checkpoint()
            raise
        finally:
            self.wall += time.perf_counter() - start
        if bar is not None:
            bar.close()
        state = s.state()
        if s.t < t_end * (1 - 1e-12):  # stopped early on request
            self.write_checkpoint()
            return state
        self.finished = True
        if self.paths is not None:
            write_snapshot(self.paths.final, state, cfg, diagnostics=s.history,
                           checkpoint=s.checkpoint_data(), attrs=self._attrs())
            if self.paths.checkpoint.exists():
                self.paths.checkpoint.unlink()
        if progress:
            print(self.summary(), file=sys.stderr)
        return state

    def summary(self) -> str:
        """A short end-of-run report: steps, speed, step limits, conservation, damage."""
        s = self.solver
        H = s.history
        state = s.state()
        lines = [f"sph: t = {s.t:.4g} s after {s.step_count} steps "
                 f"({self.steps_run} in this session, {self.wall:.1f} s wall"
                 + (f", {self.steps_run / self.wall:.2f} steps/s, "
                    f"{self.pairs / self.wall:.3g} pair interactions/s" if self.wall > 0 else "")
                 + ")"]
        if len(H["dt"]) > 1:
            crit = H["criterion"][1:]
            dts = H["dt"][1:]
            parts = []
            for code in np.unique(crit):
                sel = crit == code
                parts.append(f"{CRITERION_NAMES[code]} {sel.mean():.0%} (median dt {np.median(dts[sel]):.2e} s)")
            lines.append("     step limited by: " + ", ".join(parts))
        E = H["kinetic_energy"] + H["internal_energy"] + H["potential_energy"]
        dE = (E[-1] - E[0]) / abs(E[0]) if E[0] != 0 else float("nan")
        p0 = H["momentum"][0]
        dp = np.linalg.norm(H["momentum"][-1] - p0) / max(np.linalg.norm(p0), 1e-300)
        lines.append(f"     energy error {dE:+.2e} (relative), momentum change {dp:.1e} (relative)")
        D = state.damage
        tgt = state.body == TARGET
        lines.append(f"     target damage: mean {D[tgt].mean():.3f}, "
                     f"{(D[tgt] > 0.99).mean():.1%} of particles fully damaged (D > 0.99)")
        return "\n".join(lines)


def run(config: FragmentationConfig, progress: bool = True, snapshot_path=None,
        resume: bool = False) -> ParticleState:
    """Run the fragmentation phase of ``config`` to ``config.t_handoff``; return the state.

    ``progress``: a progress line on stderr (simulated time, steps/s, the step
    limit) and an end summary. ``snapshot_path``: the output file (module
    docstring); None writes nothing. ``resume``: continue from the checkpoint
    next to ``snapshot_path`` if there is one (same configuration required; a
    finished run is returned as it is). Raises :class:`SimulationError` when the
    run diverges (the last good state is then in the checkpoint file).
    """
    return FragmentationRun(config, snapshot_path=snapshot_path, resume=resume).run(progress)
