"""Synthetic post-impact states from a velocity-field model (for testing and benchmarking the
hand-off, reaccumulation and catalog stages without running the SPH solver).

This is a *model*, not physics output: an HCP lattice sphere (the paper's initial
distribution, Appendix A) of radius R is cut into fragment blocks by a Voronoi partition
whose seeds crowd towards the impact point (a fraction ``clustered`` of them Gaussian-spread
over ``cluster_width`` R around it, the rest uniform), so blocks are small near the impact and
large far from it and their sizes span a range like a real SFD (convex cells: no block is
embedded in another). Block k, of centre c_k, moves rigidly with

    v_k = v_esc [ expansion (c_k - x_s) / R + dispersion xi_k ],

a divergent flow from the source point x_s = (1 - source_depth) x_imp (x_imp = R (cos phi,
sin phi, 0), the impact point of the SPH solver's geometry; xi_k a unit Gaussian vector), and
sits at x = x0 + v_k t + strain (c_k - x_s): the blocks have been pushed apart by the fraction
``strain`` of their distance from the source, which opens the gaps a fragmented body has at
hand-off. With ``core_distance`` every particle farther than core_distance R from the impact
point forms one block at rest (the intact largest remnant of a cratering event). Particles of
one block keep overlapping (their spheres merge at hand-off).
"""
from __future__ import annotations

import math

import numpy as np

from sph.fragmentation.state import IMPACTOR, TARGET, ParticleState

G_SI = 6.674e-11

#: Scenes used by the tests and benchmarks: a cratering event (intact core, fast ejecta from the
#: impact point), a catastrophic one (whole target broken, expanding near v_esc so that much of
#: it reaccumulates) and a supercatastrophic one (small blocks, most of them unbound).
SCENES = {
    "cratering": dict(n_blocks_fraction=0.05, clustered=0.7, cluster_width=0.3, expansion=10.0, source_depth=0.3,
                      strain=0.3, dispersion=0.1, core_distance=0.55, t=10.0),
    "catastrophic": dict(n_blocks_fraction=0.08, clustered=0.5, cluster_width=0.5, expansion=0.85, source_depth=1.3,
                         strain=0.3, dispersion=0.1, core_distance=None, t=10.0),
    "supercatastrophic": dict(n_blocks_fraction=0.4, clustered=0.5, cluster_width=0.5, expansion=1.6,
                              source_depth=1.3, strain=0.4, dispersion=0.2, core_distance=None, t=10.0),
}


def hcp_sphere(n: int, radius: float) -> np.ndarray:
    """About ``n`` points of a hexagonal-close-packed lattice inside a sphere of ``radius`` [m]."""
    if int(n) < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    best = None
    a0 = (math.sqrt(2.0) * 4.0 / 3.0 * math.pi * radius ** 3 / n) ** (1.0 / 3.0)
    for s in np.linspace(0.95, 1.05, 41):
        pts = _hcp_points(radius, a0 * s)
        if best is None or abs(pts.shape[0] - n) < abs(best.shape[0] - n):
            best = pts
    return best


def _hcp_points(radius: float, a: float) -> np.ndarray:
    r = 0.5 * a
    dz = 2.0 * math.sqrt(6.0) / 3.0 * r
    nk, nj, ni = int(radius / dz) + 2, int(radius / (math.sqrt(3.0) * r)) + 2, int(radius / a) + 2
    K, J, I = np.meshgrid(np.arange(-nk, nk + 1), np.arange(-nj, nj + 1), np.arange(-ni, ni + 1), indexing="ij")
    x = (2.0 * I + ((J + K) % 2)) * r
    y = math.sqrt(3.0) * (J + (K % 2) / 3.0) * r
    pts = np.stack([x.ravel(), y.ravel(), (dz * K).ravel()], axis=1)
    return pts[np.einsum("ij,ij->i", pts, pts) <= radius ** 2]


def block_state(x, v_blocks, block, *, density: float, t: float, shift=None, body=None, u=None,
                damage=None) -> ParticleState:
    """A ParticleState of lattice points ``x`` (at t = 0, moved by ``shift`` (N, 3) if given)
    moving rigidly with the velocity of their block (``v_blocks[block]``), drifted to time
    ``t``; equal masses filling the lattice cells (m = rho a^3 / sqrt(2) for the spacing a of
    ``x``). Pressure and stress are zero (relaxed)."""
    x = np.asarray(x, float)
    n = x.shape[0]
    d = float(np.sqrt(np.min(np.sum((x[1:] - x[0]) ** 2, axis=1)))) if n > 1 else 1.0  # lattice spacing
    s = ParticleState.empty(n, t=t)
    vel = np.asarray(v_blocks, float)[block]
    s.x[:] = x + vel * t + (0.0 if shift is None else shift)
    s.v[:] = vel
    s.m[:] = density * d ** 3 / math.sqrt(2.0)
    s.rho[:] = density
    s.h[:] = 1.2 * d
    s.cs[:] = 3144.7
    s.damage[:] = 1.0 if damage is None else damage
    s.u[:] = 0.0 if u is None else u
    s.body[:] = TARGET if body is None else body
    return s


def synthetic_breakup(n: int, scene: str = "catastrophic", *, D_pb: float = 10e3, density: float = 2700.0,
                      phi: float = 45.0, seed: int = 0, impactor_particles: int = 0, impactor_speed: float = 3e3,
                      **overrides) -> ParticleState:
    """A post-impact state of about ``n`` target particles from the velocity-field model above.

    ``scene`` is a key of :data:`SCENES`; keyword ``overrides`` replace its parameters
    (n_blocks_fraction, clustered, cluster_width, expansion, source_depth, strain, dispersion,
    core_distance, t).
    ``impactor_particles`` > 0 adds that many impactor particles (body 1) leaving the impact
    point at ``impactor_speed`` [m/s], spread over 10 deg, with the cell mass of the target.
    """
    if scene not in SCENES:
        raise ValueError(f"scene must be one of {', '.join(SCENES)}, got {scene!r}")
    p = dict(SCENES[scene])
    unknown = set(overrides) - set(p)
    if unknown:
        raise ValueError(f"unknown scene parameter(s) {sorted(unknown)}; allowed: {sorted(p)}")
    p.update(overrides)
    rng = np.random.default_rng(seed)
    R = 0.5 * D_pb
    x = hcp_sphere(n, R)
    M = density * 4.0 / 3.0 * math.pi * R ** 3
    v_esc = math.sqrt(2.0 * G_SI * M / R)
    ph = math.radians(phi)
    n_imp = np.array([math.cos(ph), math.sin(ph), 0.0])
    x_imp = R * n_imp
    k = max(2, int(p["n_blocks_fraction"] * x.shape[0]))
    n_cl = int(round(p["clustered"] * k))
    seeds = rng.normal(size=(k, 3))
    seeds[n_cl:] *= (R * rng.random(k - n_cl) ** (1.0 / 3.0) / np.linalg.norm(seeds[n_cl:], axis=1))[:, None]
    seeds[:n_cl] = x_imp + p["cluster_width"] * R * seeds[:n_cl]
    from scipy.spatial import cKDTree

    block = cKDTree(seeds).query(x)[1].astype(np.int64)  # Voronoi cells of the seeds
    if p["core_distance"] is not None:
        core = np.linalg.norm(x - x_imp, axis=1) > p["core_distance"] * R
        block[core] = k
    nb = k + 1
    centre = np.zeros((nb, 3))
    np.add.at(centre, block, x)
    cnt = np.bincount(block, minlength=nb)
    centre[cnt > 0] /= cnt[cnt > 0, None]
    x_s = (1.0 - p["source_depth"]) * x_imp
    v = v_esc * (p["expansion"] * (centre - x_s) / R + p["dispersion"] * rng.normal(size=(nb, 3)))
    shift = p["strain"] * (centre - x_s)
    if p["core_distance"] is not None:
        v[k] = 0.0
        shift[k] = 0.0
    state = block_state(x, v, block, density=density, t=p["t"], shift=shift[block])
    if impactor_particles > 0:
        dirs = rng.normal(size=(impactor_particles, 3)) * math.radians(10.0) + np.array([-1.0, 0.0, 0.0])
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        vi = impactor_speed * dirs
        a = (state.m[0] * math.sqrt(2.0) / density) ** (1.0 / 3.0)
        xi = x_imp + 3.0 * a * rng.normal(size=(impactor_particles, 3)) + vi * p["t"]
        imp = ParticleState.empty(impactor_particles, t=p["t"])
        imp.x[:], imp.v[:] = xi, vi
        imp.m[:], imp.rho[:], imp.h[:], imp.cs[:] = state.m[0], density, state.h[0], 3144.7
        imp.damage[:] = 1.0
        imp.body[:] = IMPACTOR
        state = ParticleState.concatenate([state, imp])
    # net momentum zero, as after a real impact in the barycentric frame
    state.v[:] -= state.momentum() / state.total_mass()
    state.x[:] -= state.centre_of_mass()
    return state


def virial_clump(n: int, kinetic_ratio: float, *, radius: float = 2e3, sphere_radius: float = 60.0,
                 density: float = 2700.0, seed: int = 0, G: float = G_SI):
    """A clump of ``n`` equal, non-overlapping spheres (``sphere_radius`` [m]) spread uniformly in
    a ball of ``radius`` [m], at rest on average, with random isotropic velocities scaled so that
    their kinetic energy is ``kinetic_ratio`` times the magnitude of the clump's gravitational
    energy W = -sum G m_i m_j / r_ij (0.5: virial equilibrium; 1: zero total energy, the knife
    edge between reaccumulation and dispersal). Returns :class:`sph.handoff.spheres.Bodies`."""
    from sph.handoff import Bodies

    if int(n) < 2:
        raise ValueError(f"n must be >= 2, got {n}")
    if not kinetic_ratio >= 0.0:
        raise ValueError(f"kinetic_ratio must be >= 0, got {kinetic_ratio}")
    rng = np.random.default_rng(seed)
    x = np.empty((0, 3))
    while x.shape[0] < n:  # rejection: uniform in the ball, no two spheres overlapping
        c = rng.uniform(-radius, radius, size=3)
        if c @ c <= radius * radius and (x.shape[0] == 0 or np.min(np.sum((x - c) ** 2, axis=1)) > (2.2 * sphere_radius) ** 2):
            x = np.vstack([x, c])
    m = np.full(n, density * 4.0 / 3.0 * math.pi * sphere_radius ** 3)
    v = rng.normal(size=(n, 3))
    v -= v.mean(axis=0)
    x -= x.mean(axis=0)
    iu = np.triu_indices(n, 1)
    W = -np.sum(G * m[iu[0]] * m[iu[1]] / np.linalg.norm(x[iu[0]] - x[iu[1]], axis=1))
    T = 0.5 * np.sum(m * np.einsum("ij,ij->i", v, v))
    v *= math.sqrt(kinetic_ratio * abs(W) / T)
    return Bodies(x, v, m, np.full(n, sphere_radius))
