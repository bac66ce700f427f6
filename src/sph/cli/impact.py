"""``breakups impact``: one impact from SPH fragmentation to the fragment catalog.

Runs the four stages of :mod:`sph.pipeline` (fragment, hand-off, reaccumulate, catalog) in an
output directory, each checkpointed; ``--resume`` continues a killed run there. Prints a
summary: M_lr/M_pb, M_lf/M_pb, the SFD slope q (Eq. 15), the number of fragments and the wall
time per stage; writes catalog.h5 (read it with ``sph.read_catalog``) and PNG plots of the
SFD, the speed histogram and the angular distribution.

The reaccumulation presets: ``paper`` is the paper's dt = 5 s x 50,000 steps with every
shortcut off; ``fast`` (default) adds the validated cheaper settings of docs/performance.md
(section "sph: hand-off and reaccumulation").
"""
from __future__ import annotations

import argparse

#: 1e4: the default scene then forms multi-particle fragments with a fitted
#: q (N = 1000 gives M_lr/M_pb = 0.77, 317 single-particle bodies; docs/fragments.md).
DEFAULT_N = 10_000
#: the reaccumulation presets (module docstring)
PRESETS = ("fast", "paper")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "impact", help="run one impact: SPH fragmentation, hand-off, N-body reaccumulation, fragment catalog",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sc = p.add_argument_group("scene (ignored with --config or --from-state)")
    sc.add_argument("--d-pb", type=float, default=10.0, metavar="KM", help="parent-body diameter [km] (default 10)")
    proj = sc.add_mutually_exclusive_group()
    proj.add_argument("--d-proj", type=float, metavar="KM", help="projectile diameter [km]")
    proj.add_argument("--q-ratio", type=float, metavar="X", help="projectile sized for Q/Q*_D = X (Eq. 14)")
    proj.add_argument("--q-eff-ratio", type=float, metavar="X",
                      help="projectile sized for Q_eff/Q*_D = X (Eqs. 18-20); default 1")
    sc.add_argument("--v-imp", type=float, default=5.0, metavar="KM/S", help="impact speed [km/s] (default 5)")
    sc.add_argument("--phi", type=float, default=45.0, metavar="DEG", help="impact angle [deg] (default 45)")
    sc.add_argument("-n", "--n-target", type=int, default=DEFAULT_N, metavar="N",
                    help=f"SPH particles in the target (default {DEFAULT_N}; the paper used 1e5)")
    sc.add_argument("--seed", type=int, default=0, help="seed of the flaw distribution (default 0)")
    sc.add_argument("--t-handoff", type=float, default=10.0, metavar="S", help="hand-off time [s] (default 10)")
    nb = p.add_argument_group("reaccumulation (--preset is ignored with --config; --dt, --n-steps are not)")
    nb.add_argument("--preset", choices=PRESETS, default="fast",
                    help="paper: dt 5 s x 50,000 steps, no shortcut; fast (default): validated shortcuts")
    nb.add_argument("--contact-rule", choices=("bound", "overlap", "mutual", "approaching"),
                    help="which touching spheres merge, at the hand-off and in the N-body phase "
                         "(default mutual; see sph.handoff.contacts.contact_pairs)")
    nb.add_argument("--collision-model", choices=("merge", "merge_or_bounce"),
                    help="what a new contact in the N-body phase does: merge (default; the paper's "
                         "perfect sticking) or merge_or_bounce (OpenSPH's; see sph.reaccumulation.collisions)")
    nb.add_argument("--dt", type=float, metavar="S", help="N-body time step [s] (overrides the preset)")
    nb.add_argument("--n-steps", type=int, metavar="N", help="number of N-body steps (overrides the preset)")
    p.add_argument("--config", metavar="TOML", help="full run configuration (as written to <out>/config.toml)")
    p.add_argument("--from-state", metavar="H5", help="start from this SPH snapshot instead of running the SPH stage")
    p.add_argument("--previous-state", metavar="H5", help="an earlier snapshot of the same run (damage condition)")
    p.add_argument("-o", "--out", default="impact_run", metavar="DIR", help="output directory (default impact_run)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoints")
    p.add_argument("--no-progress", action="store_true", help="no progress lines")
    p.set_defaults(func=run)


def build_config(args):
    """The :class:`sph.pipeline.ImpactConfig` the arguments describe."""
    from sph.pipeline import ImpactConfig

    if args.config:
        cfg = ImpactConfig.from_toml(args.config)
    else:
        scene = None
        if not args.from_state:
            from sph.fragmentation.config import Scene

            proj = {"d_proj": args.d_proj * 1e3} if args.d_proj is not None else (
                {"q_ratio": args.q_ratio} if args.q_ratio is not None else {"q_eff_ratio": args.q_eff_ratio or 1.0})
            scene = Scene(D_pb=args.d_pb * 1e3, v_imp=args.v_imp * 1e3, phi=args.phi, n_target=args.n_target, **proj)
        cfg = scene_config(scene, t_handoff=args.t_handoff, seed=args.seed, preset=args.preset)
    return override(cfg, dt=args.dt, n_steps=args.n_steps, contact_rule=args.contact_rule,
                    collision_model=args.collision_model)


def scene_config(scene, *, t_handoff: float = 10.0, seed: int = 0, preset: str = "fast"):
    """The :class:`sph.pipeline.ImpactConfig` of ``breakups impact`` for a :class:`sph.fragmentation.config.Scene`
    (None: a run from a given state): a snapshot at 0.8 t_handoff, the reaccumulation ``preset``."""
    from sph.pipeline import ImpactConfig, fast_reaccumulation, paper_reaccumulation

    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    frag = None
    if scene is not None:
        from sph.fragmentation.config import FragmentationConfig

        frag = FragmentationConfig(scene=scene, t_handoff=t_handoff, seed=seed, output_times=(0.8 * t_handoff,))
    re = fast_reaccumulation() if preset == "fast" else paper_reaccumulation()
    return ImpactConfig(fragmentation=frag, reaccumulation=re)


def override(cfg, *, dt=None, n_steps=None, contact_rule=None, collision_model=None):
    """``cfg`` with the N-body step, step count, contact rule (of both stages) and collision model
    replaced where given."""
    import dataclasses

    changes, outer = {}, {}
    if dt is not None:
        changes["dt"] = dt
    if n_steps is not None:
        changes["n_steps"] = n_steps
    if collision_model is not None:
        changes["collision_model"] = collision_model
    if contact_rule is not None:  # both stages at once: ImpactConfig checks that they agree
        changes["contact_rule"] = contact_rule
        outer["handoff"] = dataclasses.replace(cfg.handoff, contact_rule=contact_rule)
    if changes:
        outer["reaccumulation"] = dataclasses.replace(cfg.reaccumulation, **changes)
    return dataclasses.replace(cfg, **outer) if outer else cfg


def run(args) -> int:
    import math

    from sph.pipeline import run_impact
    from sph.fragmentation.snapshots import read_snapshot

    cfg = build_config(args)
    state = read_snapshot(args.from_state, groups=False).state if args.from_state else None
    previous = read_snapshot(args.previous_state, groups=False).state if args.previous_state else None
    result = run_impact(cfg, args.out, resume=args.resume, progress=not args.no_progress, state=state,
                        previous=previous)
    s = result.catalog.summary()

    def fmt(x, why):
        return f"n/a ({why})" if isinstance(x, float) and math.isnan(x) else f"{x:.4g}"

    fit = result.catalog.fits()["power_law"] if math.isnan(s["q"]) else None  # only for its reason
    print(f"M_lr/M_pb = {fmt(s['M_lr/M_pb'], 'no largest remnant')}")
    print(f"M_lf/M_pb = {fmt(s['M_lf/M_pb'], 'no fragment besides the largest remnant')}")
    print(f"q         = {fmt(s['q'], fit if isinstance(fit, str) else 'no fit')}   "
          f"(Eq. 15 fit of N(>D), largest remnant excluded)")
    print(f"fragments = {s['n_fragments']}")
    print("wall time per stage: " + ", ".join(f"{k} {v:.1f} s" for k, v in result.timings.items()))
    print(f"catalog   = {result.directory / 'catalog.h5'}  plots: "
          + ", ".join(str(p.name) for p in result.plots))
    return 0
