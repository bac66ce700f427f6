"""Our SPH against OpenSPH's reference states of the benchmark scene (docs/fragments.md).

    python benchmarks/bench_fragments.py window  [--legacy] [--set physics.x=v ...] [--states START END]
    python benchmarks/bench_fragments.py chain   [--legacy] [--from 1.0|3.0] [--out DIR]
    python benchmarks/bench_fragments.py own     [--legacy] [-n 10000] [--seed 0] [--out DIR]
    python benchmarks/bench_fragments.py compare [--seeds 0,1,2] [--out DIR]
    python benchmarks/bench_fragments.py groups --states A.h5 [B.h5 ...]
    python benchmarks/bench_fragments.py coarse --states FINE.h5 --cell 374 --out-state COARSE.h5
    python benchmarks/bench_fragments.py states --states A.h5 [B.h5 ...]
    python benchmarks/bench_fragments.py collisions [--states STATE PREVIOUS] [--models RULE/MODEL,...]
    python benchmarks/bench_fragments.py origins [--runs DIR ...] [--states T0 HANDOFF CATALOG ...]
    python benchmarks/bench_fragments.py contact [--legacy] [--target ours|opensph]
        [--impactor ours|opensph] [--spacing A] [--offset X,Y,Z] [--rotation-seed N]

``window``: our solver from OpenSPH's state at 0.62 s after contact (its file t = 1.0 s) to
2.62 s (its t = 3.0 s), or from START to the time of END (``--states START END``, e.g. OpenSPH
states of another resolution); prints the energy partition, the slow mass and the neighbour binding
of both states side by side, with the cost (wall time, steps, particle-steps/s).
``chain``: the same start run to OpenSPH's hand-off time (10.39 s), then our hand-off,
reaccumulation (paper preset) and catalog; prints M_lr/M_pb, M_lf/M_pb, q and the fragments
of >= 8 particles next to Eqs. (21)-(24) and to OpenSPH's own state through the same N-body code.
``own``: the whole chain from our own set-up of the scene (``breakups impact`` with the scene's
numbers). ``compare``: OpenSPH's hand-off state and ours (one run per seed) through the same
N-body code, with the issue's agreement test per seed. ``groups``: friends-of-friends groups of
the hand-off spheres and the median relative speed at fixed separations, per state. ``coarse``:
a state merged per cell into a coarser one, for ``breakups impact --from-state``. ``states``: per
snapshot, the target's damage, the energy partition, the slow mass and where the target's kinetic
energy sits. ``collisions``: one hand-off state (default OpenSPH's at 10.4 s) through our hand-off
and N-body code (fast preset) under each contact rule / collision model pair (default
mutual/merge, mutual/merge_or_bounce, bound/merge, approaching/merge, approaching/merge_or_bounce),
next to OpenSPH's own N-body on its state. ``origins``: where the catalog's bodies started: for
runs of ``breakups impact`` (``--runs``; the t = 0 state rebuilt from the run's config.toml) or
for triples of t = 0 state, hand-off state and catalog (``--states``), the largest bodies' initial
positions, and per zone of the target (core r0 < 0.7 R; outer shell split by the angle from the
impact point: impact cap < 60 deg, belt, antipodal cap > 120 deg) the mass that ends in the largest
remnant, in other bodies of >= 8 particles and as single spheres, with the zone's speed quantiles
and its speed dispersion about the zone's mean velocity at the hand-off, and the antipodal cap's
median relative speed at separations r over the binding speed of a sphere of diameter r
(``sph.handoff.diagnostics.binding_ratio``). ``contact``: the contact phase alone, to 1 s after OpenSPH's t = 0 (0.62 s after
contact), with the target's HCP lattice and the impactor taken from our set-up or OpenSPH's
t = 0 state (the impactor centred where OpenSPH's is), or an HCP target of spacing A [m] shifted by
(X, Y, Z) [m] before the sphere is cut, or our target turned by a random rotation. ``--legacy`` uses the rheology of the previous defaults (damage scaling the stress,
volume-radius damage growth, activated-fraction cap, all pairs in the stress sums); ``--set``
changes single configuration keys. Data are found in ``../shared/data`` or
``$BREAKUPS_SHARED_DATA``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

REF = "opensph_reference/opensph_1e4_d1km_5kms_45deg_t{}s.h5"
#: the keys the fragment-formation issue changed from their earlier defaults
LEGACY = {"physics": {"damaged_yield": False, "yield_softening": False, "radial_return": False},
          "numerics": {"damage_radius": "volume", "damage_cap_activated": True,
                       "sum_only_undamaged": False, "rotation_terms": True,
                       "skip_small_values": False}}


def data(rel: str) -> Path:
    if Path(rel).is_file():          # a state of the user's own (window --states)
        return Path(rel)
    root = Path(os.environ.get("BREAKUPS_SHARED_DATA", ROOT.parent / "shared" / "data"))
    p = root / rel
    if not p.is_file():
        sys.exit(f"bench_fragments: reference file {p} not found (set BREAKUPS_SHARED_DATA)")
    return p


def config(args, scene=None):
    from sph.fragmentation.config import FragmentationConfig

    doc = {"scene": scene or {"d_proj": 1e3, "v_imp": 5e3, "phi": 45.0, "n_target": 10_000}}
    if args.legacy:
        for t, kv in LEGACY.items():
            doc.setdefault(t, {}).update(kv)
    for item in args.set:
        key, value = item.split("=", 1)
        table, name = key.split(".")
        doc.setdefault(table, {})[name] = json.loads(value)
    return doc, FragmentationConfig.from_dict(doc)


def describe(label, state):
    from sph.handoff.diagnostics import energy_partition, neighbour_binding

    e = energy_partition(state, 5e3)
    b = neighbour_binding(state)
    print(f"{label:24s} {e['target_ke']:9.3f} {e['impactor_ke']:11.3f} {e['target_u']:8.3f} "
          f"{e['total']:6.3f} {e['slow_fraction']:6.3f} {e['radial_speed_median']:8.2f} "
          f"{b['ratio_median']:8.2f} {b['bound_fraction']:7.3f}")


HEADER = (f"{'state':24s} {'target KE':>9s} {'impactor KE':>11s} {'target U':>8s} {'E/E_imp':>6s} "
          f"{'slow':>6s} {'v_r med':>8s} {'v/v_esc':>8s} {'bound':>7s}")


def run_from(args, start_file, t_end, out=None):
    from sph.fragmentation.runner import _flaws_for
    from sph.fragmentation.integrator import Solver
    from sph.fragmentation.snapshots import read_snapshot, write_snapshot

    _, cfg = config(args)
    start = read_snapshot(data(start_file), groups=False).state
    s = Solver(start, cfg.material, cfg.physics, cfg.numerics, flaws=_flaws_for(start, cfg, 1e3))
    t0 = time.perf_counter()
    previous = None
    if t_end > 8.0 > s.t:
        s.run(8.0)
        previous = s.state()
    s.run(t_end)
    wall = time.perf_counter() - t0
    print(f"# our solver from {start_file} (t = {start.t:.2f} s) to {t_end} s: {s.step_count} steps, "
          f"{wall:.1f} s wall, {s.n * s.step_count / wall:.3g} particle-steps/s, energy "
          f"{s.total_energy() / s.energy0 - 1:+.2e} relative to the start")
    state = s.state()
    if out:
        write_snapshot(Path(out) / "state.h5", state, cfg)
    return state, previous


def cmd_window(args):
    from sph.fragmentation.snapshots import read_snapshot

    if args.states and len(args.states) != 2:
        sys.exit("bench_fragments window: --states takes two snapshots, START END")
    start, end = args.states or (REF.format("1.0"), REF.format("3.0"))
    ref_start = read_snapshot(data(start), groups=False).state
    ref_end = read_snapshot(data(end), groups=False).state
    # the default window keeps the end time its published figures were measured at
    ours, _ = run_from(args, start, ref_end.t if args.states else 3.005)
    print(HEADER)
    describe(f"start, t = {ref_start.t:.2f}", ref_start)
    describe(f"reference, t = {ref_end.t:.2f}", ref_end)
    describe("ours, same time", ours)


def catalog_of(state, previous, out):
    from sph.pipeline import ImpactConfig, run_impact

    run = run_impact(ImpactConfig(), out, state=state, previous=previous, progress=False,
                     log=lambda m: None)
    cat = run.catalog
    s = cat.summary()
    n8 = int((np.asarray(cat.n_particles) >= 8).sum())
    return s, n8, run.timings


def report(label, s, n8, timings):
    print(f"{label}: M_lr/M_pb = {s['M_lr/M_pb']:.3f} (Eq. 23: 0.38), M_lf/M_pb = "
          f"{s['M_lf/M_pb']:.4f} (Eq. 24: 0.025), q = {s['q']:.2f} (Eq. 21: -2.59), "
          f"{s['n_fragments']} fragments, {n8} of >= 8 particles; wall "
          + ", ".join(f"{k} {v:.0f} s" for k, v in timings.items()))


def cmd_chain(args):
    out = Path(args.out)
    state, previous = run_from(args, REF.format(args.start), 10.39)
    s, n8, tm = catalog_of(state, previous, out / "ours")
    report(f"ours from OpenSPH t = {args.start}", s, n8, tm)


def own_chain(args, seed, out):
    """Our SPH of the benchmark scene from our own set-up (seed ``seed``), then the chain."""
    from sph.fragmentation.runner import FragmentationRun
    from sph.fragmentation.snapshots import read_snapshot

    _, cfg = config(args, {"d_proj": 1e3, "v_imp": 5e3, "phi": 45.0, "n_target": args.n})
    cfg = cfg.replace(output_times=(8.0,), seed=seed)
    out.mkdir(parents=True, exist_ok=True)
    run = FragmentationRun(cfg, snapshot_path=out / "impact.h5", resume=True)
    t0 = time.perf_counter()
    state = run.run(progress=False)
    wall = time.perf_counter() - t0
    print(f"# our SPH, N = {state.n}, seed {seed}: {run.solver.step_count} steps, {wall:.0f} s wall, "
          f"{state.n * run.steps_run / max(wall, 1e-9):.3g} particle-steps/s")
    previous = read_snapshot(run.paths.snapshot(8.0), groups=False).state
    return state, catalog_of(state, previous, out / "chain")


def cmd_own(args):
    state, (s, n8, tm) = own_chain(args, args.seed, Path(args.out))
    print(HEADER)
    describe("ours at 10 s", state)
    report("ours", s, n8, tm)


def cmd_compare(args):
    """OpenSPH's hand-off state and ours (one run per seed), through the same hand-off and
    N-body code; the issue's agreement test: M_lr within 0.05, M_lf within a factor of 1.5,
    q within 0.4 of the reference's catalog."""
    from sph.fragmentation.snapshots import read_snapshot

    out = Path(args.out)
    ref = read_snapshot(data(REF.format("10.4")), groups=False).state
    prev = read_snapshot(data(REF.format("8.0")), groups=False).state
    rows = [("OpenSPH", *catalog_of(ref, prev, out / "opensph"))]
    for seed in (int(x) for x in args.seeds.split(",")):
        _, res = own_chain(args, seed, out / f"ours_seed{seed}")
        rows.append((f"ours, seed {seed}", *res))
    r = rows[0][1]
    print(f"{'SPH state':16s} {'M_lr/M_pb':>9s} {'M_lf/M_pb':>9s} {'q':>6s} {'>=8':>4s}  agreement "
          f"(|dM_lr| < 0.05, M_lf ratio < 1.5, |dq| < 0.4)")
    for label, s, n8, _ in rows:
        ok = (abs(s["M_lr/M_pb"] - r["M_lr/M_pb"]) < 0.05,
              max(s["M_lf/M_pb"] / r["M_lf/M_pb"], r["M_lf/M_pb"] / s["M_lf/M_pb"]) < 1.5,
              abs(s["q"] - r["q"]) < 0.4)
        print(f"{label:16s} {s['M_lr/M_pb']:9.3f} {s['M_lf/M_pb']:9.4f} {s['q']:6.2f} {n8:4d}  "
              + ("reference" if label == "OpenSPH" else " ".join("yes" if o else "NO" for o in ok)))


def cmd_collisions(args):
    """The N-body phase's contact rule and collision model on one hand-off state."""
    from sph.handoff import HandoffSettings
    from sph.pipeline import ImpactConfig, fast_reaccumulation, run_impact
    from sph.fragmentation.snapshots import read_snapshot

    files = args.states or [REF.format("10.4"), REF.format("8.0")]
    if len(files) != 2:
        sys.exit("bench_fragments collisions: --states takes STATE PREVIOUS")
    state, prev = (read_snapshot(data(f), groups=False).state for f in files)
    print(f"# {files[0]}: {state.n} particles at t = {state.t:.2f} s; fast preset"
          + ("; OpenSPH's own N-body on its 1e4 state: 0.366, 0.0340, -2.58, 25 of >= 8" if not args.states else ""))
    print(f"{'rule/model':28s} {'M_lr/M_pb':>9s} {'M_lf/M_pb':>9s} {'q':>6s} {'bodies':>7s} {'>=8':>4s} "
          f"{'mergers':>8s} {'bounces':>8s} {'N-body wall':>11s}")
    for item in args.models.split(","):
        rule, model = item.split("/")
        cfg = ImpactConfig(handoff=HandoffSettings(contact_rule=rule),
                           reaccumulation=fast_reaccumulation(contact_rule=rule, collision_model=model))
        run = run_impact(cfg, Path(args.out) / f"{rule}_{model}", state=state, previous=prev, progress=False,
                         log=lambda m: None)
        s, cat, re = run.catalog.summary(), run.catalog, run.reaccumulation
        n8 = int((np.asarray(cat.n_particles) >= 8).sum())
        print(f"{item:28s} {s['M_lr/M_pb']:9.3f} {s['M_lf/M_pb']:9.4f} {s['q']:6.2f} {s['n_fragments']:7d} {n8:4d} "
              f"{re.merges['t'].size:8d} {re.n_bounces:8d} {run.timings['reaccumulate']:9.0f} s", flush=True)


def cmd_contact(args):
    import math

    from sph.fragmentation.runner import _flaws_for, prepare
    from sph.fragmentation.initial import hcp_lattice, lattice_rotations, smoothing_length
    from sph.fragmentation.integrator import Solver
    from sph.fragmentation.snapshots import read_snapshot
    from sph.fragmentation.state import ParticleState

    doc, cfg = config(args)
    cfg = cfg.replace(scene=cfg.scene.__class__(**{**doc["scene"], "lattice": "aligned"}))
    ours, _, _ = prepare(cfg)
    ref = read_snapshot(data(REF.format("0.0")), groups=False).state

    def body(st, b):
        part = st.take(np.flatnonzero(st.body == b))
        part.t = 0.0
        return part

    if args.spacing:
        R, a = 0.5 * cfg.scene.D_pb, args.spacing
        off = np.array([float(c) for c in args.offset.split(",")])
        pts = hcp_lattice(R + 2 * a, a) + off
        pts = pts[np.einsum("ij,ij->i", pts, pts) <= R * R]
        target = ParticleState.empty(pts.shape[0])
        target.x[:] = pts
        target.rho[:] = cfg.material.density
        target.m[:] = cfg.material.density * 4.0 / 3.0 * math.pi * R ** 3 / pts.shape[0]
        target.h[:] = smoothing_length(target.m, target.rho, cfg.numerics.eta)
    else:
        target = body(ours if args.target == "ours" else ref, 0)
    if args.rotation_seed is not None:
        target.x[:] = target.x @ lattice_rotations(args.rotation_seed)[0].T
    imp = body(ours if args.impactor == "ours" else ref, 1)
    imp.x[:] += ref.x[ref.body == 1].mean(0) - imp.x.mean(0)
    state = ParticleState.concatenate([target, imp])
    s = Solver(state, cfg.material, cfg.physics, cfg.numerics, flaws=_flaws_for(state, cfg, 1e3))
    t0 = time.perf_counter()
    s.run(1.0)
    print(f"# contact phase: target {target.n} particles, impactor {imp.n}; {s.step_count} steps, "
          f"{time.perf_counter() - t0:.1f} s wall; energy {s.total_energy() / s.energy0 - 1:+.1e}")
    print(HEADER)
    describe("OpenSPH t = 1.0", read_snapshot(data(REF.format("1.0")), groups=False).state)
    describe("ours, same time", s.state())


def cmd_groups(args):
    """Friends-of-friends groups of touching hand-off spheres linked when their relative speed is
    below f times their mutual escape speed, and the median |dv| of target pairs at fixed
    separations, for each state in --states."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from sph.handoff.diagnostics import median_relative_speed, touching_pairs
    from sph.fragmentation.snapshots import read_snapshot

    seps = ((400, 700), (700, 1000), (1000, 1500), (1500, 2500), (2500, 4000))
    print("state: largest groups (fractions of the target) at f = 1, 2, 4, 8 | median |dv| [m/s] at "
          + ", ".join(f"{a / 1e3:g}-{b / 1e3:g}" for a, b in seps) + " km")
    for path in args.states:
        st = read_snapshot(path, groups=False).state
        i, j, ratio = touching_pairs(st)
        mt = st.m[st.body == 0].sum()
        groups = []
        for f in (1, 2, 4, 8):
            k = ratio < f
            _, lab = connected_components(coo_matrix((np.ones(k.sum()), (i[k], j[k])), shape=(st.n, st.n)),
                                          directed=False)
            g = np.sort(np.bincount(lab, weights=st.m))[::-1] / mt
            groups.append(f"{g[0]:.3f}/{g[1]:.4f}")
        med = median_relative_speed(st.x[st.body == 0], st.v[st.body == 0], seps, n_sample=1500)
        print(f"{path}: " + " ".join(groups) + " | " + " ".join(f"{z:.2f}" for z in med))


def cmd_states(args):
    """Per snapshot: time, the target's damage (mean, fully damaged, intact fractions), the
    energy partition, the slow mass, and where the target's kinetic energy sits (the share of the
    fastest 1 % of its mass; speed quantiles about its centre of mass)."""
    from sph.handoff.diagnostics import energy_partition
    from sph.fragmentation.snapshots import read_snapshot

    print(f"{'state':44s} {'t':>6s} {'mean D':>6s} {'D=1':>5s} {'D<.01':>5s} {'tgt KE':>6s} "
          f"{'imp KE':>6s} {'slow':>5s} {'v_r med':>7s} {'KE top1%':>8s} {'speed 50/70/90 % [m/s]':>22s}")
    for path in args.states:
        snap = read_snapshot(data(path), groups=False)
        st = snap.state
        tgt = st.body == 0
        D = st.damage[tgt]
        e = energy_partition(st, 5e3)
        m = st.m[tgt]
        vcm = (m[:, None] * st.v[tgt]).sum(0) / m.sum()
        speed = np.linalg.norm(st.v[tgt] - vcm, axis=1)
        order = np.argsort(speed)
        cum = np.cumsum(m[order]) / m.sum()
        q = [speed[order][np.searchsorted(cum, f)] for f in (0.5, 0.7, 0.9)]
        fastest = order[::-1]
        ke = np.cumsum((m * speed ** 2)[fastest]) / (m * speed ** 2).sum()
        top1 = ke[np.searchsorted(np.cumsum(m[fastest]) / m.sum(), 0.01)]
        print(f"{str(path)[-44:]:44s} {snap.time:6.2f} {D.mean():6.3f} {(D >= 0.999).mean():5.3f} "
              f"{(D < 0.01).mean():5.3f} {e['target_ke']:6.3f} {e['impactor_ke']:6.3f} "
              f"{e['slow_fraction']:5.3f} {e['radial_speed_median']:7.2f} {top1:8.2f} "
              f"{q[0]:8.1f} {q[1]:5.1f} {q[2]:5.1f}")


def cmd_coarse(args):
    """Merge the particles of each cubic cell of --cell metres and body into one (mass, momentum,
    volume, mass-weighted u, p, c_s and damage kept) and write the coarser state to --out-state:
    the hand-off and reaccumulation of a fine state at a coarser granularity."""
    from sph.fragmentation.initial import smoothing_length
    from sph.fragmentation.snapshots import read_snapshot, write_snapshot
    from sph.fragmentation.state import ParticleState

    st = read_snapshot(args.states[0], groups=False).state
    key = np.floor((st.x - st.x.min(0)) / args.cell).astype(np.int64)
    key = ((key[:, 0] * 100003 + key[:, 1]) * 100003 + key[:, 2]) * 2 + st.body
    inv = np.unique(key, return_inverse=True)[1].ravel()
    n = int(inv.max()) + 1
    m = np.bincount(inv, st.m, n)
    out = ParticleState.empty(n, t=st.t)
    out.m[:] = m
    for k in range(3):
        out.x[:, k] = np.bincount(inv, st.m * st.x[:, k], n) / m
        out.v[:, k] = np.bincount(inv, st.m * st.v[:, k], n) / m
    out.rho[:] = m / np.bincount(inv, st.m / st.rho, n)
    for name in ("u", "p", "cs", "damage"):
        getattr(out, name)[:] = np.bincount(inv, st.m * getattr(st, name), n) / m
    out.body[:] = np.bincount(inv, st.body, n) // np.bincount(inv, None, n).astype(np.int64)
    out.h[:] = smoothing_length(out.m, out.rho, 1.2)
    write_snapshot(args.out_state, out)
    print(f"{args.states[0]}: {st.n} particles -> {n} in {args.out_state}")


def _origins_of_run(run):
    """(x0, hand-off state, catalog path) of a ``breakups impact`` directory."""
    from sph.fragmentation.runner import prepare
    from sph.pipeline import ImpactConfig
    from sph.fragmentation.snapshots import read_snapshot

    run = Path(run)
    x0 = prepare(ImpactConfig.from_toml(run / "config.toml").fragmentation)[0].x
    return x0, read_snapshot(run / "impact.h5", groups=False).state, run / "catalog.h5"


def cmd_origins(args):
    """Initial positions of the catalog's bodies and, per zone of the target, where its mass ends
    (the module docstring lists the zones)."""
    import h5py

    from sph.handoff.diagnostics import SEPARATION_BINS, binding_ratio
    from sph.fragmentation.snapshots import read_snapshot

    if len(args.states) % 3:
        sys.exit("bench_fragments origins: --states takes triples T0 HANDOFF CATALOG")
    cases = [(str(r), *_origins_of_run(r)) for r in args.runs]
    for k in range(0, len(args.states), 3):
        t0, end, cat = args.states[k:k + 3]
        cases.append((end, read_snapshot(data(t0), groups=False).state.x, read_snapshot(data(end), groups=False).state,
                      Path(cat)))
    for label, x0, st, cat in cases:
        with h5py.File(cat, "r") as c:
            frag, mass = c["particles/fragment"][:], c["fragments/mass"][:]
        if not len(frag) == len(x0) == st.n:
            sys.exit(f"bench_fragments origins: {label}: {len(x0)} particles at t = 0, {st.n} at the hand-off, "
                     f"{len(frag)} in {cat}")
        tgt = st.body == 0
        centre = (st.m[tgt, None] * x0[tgt]).sum(0) / st.m[tgt].sum()
        imp = (st.m[~tgt, None] * x0[~tgt]).sum(0) / st.m[~tgt].sum() - centre
        rel = x0 - centre
        r0 = np.linalg.norm(rel, axis=1)
        R = r0[tgt].max()
        cos = rel @ (imp / np.linalg.norm(imp)) / np.maximum(r0, 1e-9)
        vcm = (st.m[tgt, None] * st.v[tgt]).sum(0) / st.m[tgt].sum()
        counts = np.bincount(frag, minlength=len(mass))
        lr = int(np.argmax(mass))
        print(f"{label}: {st.n} particles, R = {R / 1e3:.2f} km; largest bodies (fraction of the total mass, "
              f"particles, initial centre r0/R and angle from the impact point, r0/R range):")
        for b in np.argsort(-mass)[:4]:
            sel = frag == b
            c = rel[sel].mean(0)
            ang = np.degrees(np.arccos(np.clip(c @ imp / (np.linalg.norm(c) * np.linalg.norm(imp)), -1, 1)))
            print(f"    {mass[b] / mass.sum():.4f} {sel.sum():6d}  {np.linalg.norm(c) / R:.2f} at {ang:5.1f} deg  "
                  f"{r0[sel].min() / R:.2f}-{r0[sel].max() / R:.2f}")
        zones = {"core r0 < 0.7 R": tgt & (r0 < 0.7 * R),
                 "impact cap < 60 deg": tgt & (r0 >= 0.7 * R) & (cos > 0.5),
                 "belt 60-120 deg": tgt & (r0 >= 0.7 * R) & (np.abs(cos) <= 0.5),
                 "antipodal cap > 120 deg": tgt & (r0 >= 0.7 * R) & (cos < -0.5)}
        print(f"    {'zone':24s} {'mass':>5s} {'in LR':>6s} {'>=8':>6s} {'single':>6s} "
              f"{'speed 25/50/75 [m/s]':>20s} {'dispersion':>10s}")
        for name, sel in zones.items():
            w = st.m[sel]
            fr = frag[sel]
            v = st.v[sel] - vcm
            speed = np.linalg.norm(v, axis=1)
            disp = np.sqrt((w * ((v - (w[:, None] * v).sum(0) / w.sum()) ** 2).sum(1)).sum() / w.sum())
            share = lambda k: float(w[k].sum() / w.sum())  # noqa: E731
            print(f"    {name:24s} {w.sum() / st.m[tgt].sum():5.3f} {share(fr == lr):6.3f} "
                  f"{share((counts[fr] >= 8) & (fr != lr)):6.3f} {share(counts[fr] == 1):6.3f} "
                  f"{' '.join(f'{q:6.1f}' for q in np.percentile(speed, [25, 50, 75]))} {disp:10.1f}")
        cap = zones["antipodal cap > 120 deg"]
        print("    antipodal cap, median |dv| / v_b(r) at separations r "
              + " ".join(f"{a / 1e3:g}-{b / 1e3:g}" for a, b in SEPARATION_BINS) + " km: "
              + " ".join("-" if np.isnan(z) else f"{z:.2f}" for z in binding_ratio(st.x[cap], st.v[cap])))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("command", choices=("window", "chain", "own", "compare", "contact", "groups", "coarse",
                                       "states", "collisions", "origins"))
    p.add_argument("--states", nargs="+", default=[], metavar="H5", help="snapshots for groups / coarse, START END of window")
    p.add_argument("--runs", nargs="+", default=[], metavar="DIR", help="breakups impact directories of origins")
    p.add_argument("--cell", type=float, default=374.0, help="cell size of coarse [m]")
    p.add_argument("--out-state", default="coarse.h5", help="output snapshot of coarse")
    p.add_argument("--legacy", action="store_true", help="the previous rheology defaults")
    p.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=JSON")
    p.add_argument("--from", dest="start", default="1.0", choices=("1.0", "3.0"))
    p.add_argument("-n", type=int, default=10_000)
    p.add_argument("--seed", type=int, default=0, help="flaw and lattice seed of `own`")
    p.add_argument("--seeds", default="0,1,2", help="seeds of `compare`, comma-separated")
    p.add_argument("--out", default="/tmp/bench_fragments")
    p.add_argument("--target", default="ours", choices=("ours", "opensph"))
    p.add_argument("--impactor", default="ours", choices=("ours", "opensph"))
    p.add_argument("--spacing", type=float, default=None, help="HCP target of this spacing [m]")
    p.add_argument("--offset", default="0,0,0", help="lattice shift X,Y,Z [m] (with --spacing)")
    p.add_argument("--rotation-seed", type=int, default=None)
    p.add_argument("--models", default="mutual/merge,mutual/merge_or_bounce,bound/merge,approaching/merge,"
                                        "approaching/merge_or_bounce",
                   help="RULE/MODEL pairs of `collisions`, comma-separated")
    args = p.parse_args(argv)
    {"window": cmd_window, "chain": cmd_chain, "own": cmd_own, "compare": cmd_compare,
     "contact": cmd_contact, "groups": cmd_groups, "coarse": cmd_coarse,
     "states": cmd_states, "collisions": cmd_collisions, "origins": cmd_origins}[args.command](args)


if __name__ == "__main__":
    main()
