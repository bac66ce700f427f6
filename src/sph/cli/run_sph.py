"""``breakups sph``: run the SPH fragmentation phase of one impact to t_handoff.

The scene (target, projectile, speed, angle, resolution) comes from the options,
on top of an optional TOML configuration (``--config``; see ``sph.fragmentation.config``); the
effective configuration is stored in every output file. Lengths in km, speeds in
km/s on the command line (SI in the TOML file). Example, the paper's 10 km target
hit by a 1 km projectile at 5 km/s and 45 deg with 1e4 particles, for 1 s:

    breakups sph --d-proj 1 --v-imp 5 --phi 45 --n-target 10000 --t-handoff 1 -o impact.h5
"""
from __future__ import annotations

import argparse
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sph", help="SPH fragmentation of one impact (Section 2.1) to t_handoff",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", metavar="TOML", help="start from this configuration file")
    p.add_argument("--d-pb", type=float, metavar="KM", help="target diameter [km] (default 10)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--d-proj", type=float, metavar="KM", help="projectile diameter [km] (default 1)")
    g.add_argument("--q-ratio", type=float, metavar="X", help="projectile sized for Q/Q*_D = X")
    g.add_argument("--q-eff-ratio", type=float, metavar="X", help="projectile sized for Q_eff/Q*_D = X")
    p.add_argument("--v-imp", type=float, metavar="KM/S", help="impact speed [km/s] (default 5)")
    p.add_argument("--phi", type=float, metavar="DEG", help="impact angle from the normal, [0, 90) (default 45)")
    p.add_argument("--n-target", type=int, metavar="N", help="target particles (default 100000)")
    p.add_argument("--n-impactor", type=int, metavar="N",
                   help="impactor particles (default: max(100, N_target (d/D_pb)^3), as in the paper; "
                   "at least 10, fewer than 100 warns)")
    p.add_argument("--t-handoff", type=float, metavar="S", help="end time [s] (default 10)")
    p.add_argument("--output-times", metavar="T1,T2,...", help="snapshot times [s]")
    p.add_argument("--seed", type=int, help="random seed of the flaw distribution (default 0)")
    p.add_argument("-o", "--output", default="sph_fragmentation.h5", metavar="FILE.h5",
                   help="final state (snapshots in FILE_snapshots/, checkpoint FILE.checkpoint.h5)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint of --output")
    p.add_argument("--threads", type=int, metavar="N", help="numba threads (default: all cores)")
    p.add_argument("--write-config", metavar="TOML", help="write the effective configuration and exit")
    p.add_argument("--quiet", action="store_true", help="no progress line or summary")
    p.set_defaults(func=run)


def build_config(args):
    """The FragmentationConfig of the parsed options (ValueError on bad input)."""
    import dataclasses

    from sph.fragmentation.config import FragmentationConfig, Scene

    cfg = FragmentationConfig.from_toml(args.config) if args.config else FragmentationConfig()
    scene = dataclasses.asdict(cfg.scene)
    if args.d_proj is not None or args.q_ratio is not None or args.q_eff_ratio is not None:
        scene.update(d_proj=None, q_ratio=None, q_eff_ratio=None)
    for key, value, scale in (("D_pb", args.d_pb, 1e3), ("d_proj", args.d_proj, 1e3),
                              ("q_ratio", args.q_ratio, 1.0), ("q_eff_ratio", args.q_eff_ratio, 1.0),
                              ("v_imp", args.v_imp, 1e3), ("phi", args.phi, 1.0),
                              ("n_target", args.n_target, None), ("n_impactor", args.n_impactor, None)):
        if value is not None:
            scene[key] = value * scale if scale is not None else value
    changes = {"scene": Scene(**scene)}
    if args.t_handoff is not None:
        changes["t_handoff"] = args.t_handoff
    if args.output_times:
        try:
            changes["output_times"] = tuple(float(t) for t in args.output_times.split(","))
        except ValueError:
            raise ValueError(f"--output-times must be comma-separated numbers [s], got {args.output_times!r}") from None
    if args.seed is not None:
        changes["seed"] = args.seed
    return cfg.replace(**changes)


def run(args) -> int:
    cfg = build_config(args)
    if args.write_config:
        cfg.write_toml(args.write_config)
        print(f"configuration written to {args.write_config}")
        return 0
    if args.threads is not None:
        import numba

        if not 1 <= args.threads <= numba.config.NUMBA_NUM_THREADS:
            raise ValueError(f"--threads must be in [1, {numba.config.NUMBA_NUM_THREADS}], got {args.threads}")
        numba.set_num_threads(args.threads)
    from sph.fragmentation.runner import run as run_fragmentation
    from sph.fragmentation.integrator import SimulationError

    d = cfg.scene.projectile_diameter(cfg.material.density)
    if not args.quiet:
        print(f"sph: D_pb = {cfg.scene.D_pb / 1e3:g} km, d = {d / 1e3:.4g} km, "
              f"v = {cfg.scene.v_imp / 1e3:g} km/s, phi = {cfg.scene.phi:g} deg, "
              f"N_target ~ {cfg.scene.n_target}, t_handoff = {cfg.t_handoff:g} s -> {args.output}",
              file=sys.stderr)
    try:
        run_fragmentation(cfg, progress=not args.quiet, snapshot_path=args.output, resume=args.resume)
    except SimulationError as exc:
        print(f"breakups sph: error: {exc}", file=sys.stderr)
        return 3
    if not args.quiet:
        print(f"sph: final state written to {args.output}", file=sys.stderr)
    return 0
