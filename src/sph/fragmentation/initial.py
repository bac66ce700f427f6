r"""Initial conditions: HCP lattice spheres, the impactor placement, body ids.

Appendix A of the paper: particles on a hexagonal-close-packed lattice (even, with
the best interpolation of the simple choices), the target at rest, the impactor
moving with the impact speed, neither rotating.

Lattice. Nearest-neighbour distance a, number density sqrt(2) / a^3. The spacing
is searched near a0 = (sqrt(2) V / N)^(1/3) for the lattice whose count inside
the sphere is closest to the request (lattice counts jump, so N is matched to
about 1 % for N >~ 1000). Every particle gets m = rho0 V / N_actual (V the exact
sphere volume), rho = rho0, u = 0, S = 0, D = 0 and
h = eta (m / rho0)^(1/3) (eta = ``Numerics.eta``).

Impact geometry. Target of diameter D_pb centred at the origin, at rest.
Impactor of diameter d centred on the line (cos phi, sin phi, 0) through the
target's centre, touching the target (see :func:`impact_scene`), moving with velocity (-v_imp, 0, 0): at first contact the line of centres makes
the angle phi with the velocity, i.e. phi is the impact angle measured from the
surface normal (phi = 0 head-on), as in the paper.

Lattice orientation: aligned with the axes, or (the default of ``Scene.lattice``) turned
by a random rotation drawn from the run's seed (:func:`lattice_rotations`).

Impactor resolution (Table 1: 100-630 particles with 1e5 in the target): the
paper's numbers are N_imp = max(100, N_target (d / D_pb)^3), i.e. the target's
particle size for the largest impactor (d = 1.848 km gives 631) and at least 100
particles (smaller particles than the target's) for small ones.
"""
from __future__ import annotations

import math

import numpy as np

from sph.fragmentation.config import IMPACTOR_PARTICLE_FLOOR
from sph.fragmentation.state import IMPACTOR, TARGET, ParticleState

_SQRT2 = math.sqrt(2.0)


def hcp_lattice(radius: float, spacing: float) -> np.ndarray:
    """HCP lattice points (N, 3) with nearest-neighbour distance ``spacing`` inside a sphere.

    The lattice has a site at the centre (the origin); layers are stacked along z
    (ABAB...).
    """
    r = 0.5 * spacing
    dz = 2.0 * math.sqrt(6.0) / 3.0 * r
    dy = math.sqrt(3.0) * r
    nk = int(math.ceil(radius / dz)) + 1
    nj = int(math.ceil(radius / dy)) + 2
    ni = int(math.ceil(radius / (2.0 * r))) + 2
    k = np.arange(-nk, nk + 1)
    j = np.arange(-nj, nj + 1)
    i = np.arange(-ni, ni + 1)
    K, J, I = np.meshgrid(k, j, i, indexing="ij")
    x = (2.0 * I + ((J + K) % 2)) * r
    y = math.sqrt(3.0) * (J + (K % 2) / 3.0) * r
    z = dz * K
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    keep = np.einsum("ij,ij->i", pts, pts) <= radius * radius * (1.0 + 1e-12)
    return np.ascontiguousarray(pts[keep])


def hcp_box(lengths, spacing: float) -> np.ndarray:
    """HCP lattice points (N, 3) with nearest-neighbour distance ``spacing`` in the box
    [0, Lx) x [0, Ly) x [0, Lz) (for slabs and bars of the verification tests)."""
    L = np.asarray(lengths, dtype=np.float64)
    r = 0.5 * spacing
    dz = 2.0 * math.sqrt(6.0) / 3.0 * r
    dy = math.sqrt(3.0) * r
    k = np.arange(int(math.ceil(L[2] / dz)))
    j = np.arange(int(math.ceil(L[1] / dy)))
    i = np.arange(int(math.ceil(L[0] / (2.0 * r))) + 1)
    K, J, I = np.meshgrid(k, j, i, indexing="ij")
    x = (2.0 * I + ((J + K) % 2)) * r
    y = math.sqrt(3.0) * (J + (K % 2) / 3.0) * r
    z = dz * K
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    keep = np.all((pts >= 0.0) & (pts < L), axis=1)
    return np.ascontiguousarray(pts[keep])


def hcp_sphere(n: int, radius: float) -> tuple[np.ndarray, float]:
    """``(positions, spacing)`` of the HCP lattice sphere whose count is closest to ``n``."""
    n = int(n)
    if n < 1:
        raise ValueError(f"number of particles must be >= 1, got {n}")
    if not (radius > 0.0 and math.isfinite(radius)):
        raise ValueError(f"radius must be finite and > 0 m, got {radius!r}")
    if n == 1:
        return np.zeros((1, 3)), 2.0 * radius
    volume = 4.0 / 3.0 * math.pi * radius ** 3
    a0 = (_SQRT2 * volume / n) ** (1.0 / 3.0)
    best = None
    width, count = (0.04, 41) if n >= 1000 else (0.12, 241)
    for s in np.linspace(1.0 - width, 1.0 + width, count):
        pts = hcp_lattice(radius, a0 * s)
        err = abs(pts.shape[0] - n)
        if best is None or err < best[0]:
            best = (err, pts, a0 * s)
        if err == 0:
            break
    return best[1], best[2]


def smoothing_length(m, rho, eta: float):
    """h = eta (m / rho)^(1/3)."""
    return eta * np.cbrt(np.asarray(m) / np.asarray(rho))


def lattice_body(n: int, diameter: float, density: float, eta: float, *, body: int = TARGET,
                 centre=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0), rotation=None) -> ParticleState:
    """A homogeneous sphere of about ``n`` particles at ``centre`` moving with ``velocity``;
    ``rotation`` (3x3) turns the lattice about the sphere's centre (same count)."""
    radius = 0.5 * diameter
    pts, _ = hcp_sphere(n, radius)
    if rotation is not None:
        pts = pts @ np.asarray(rotation, dtype=np.float64).T
    count = pts.shape[0]
    volume = 4.0 / 3.0 * math.pi * radius ** 3
    s = ParticleState.empty(count)
    s.x[:] = pts + np.asarray(centre, dtype=np.float64)
    s.v[:] = np.asarray(velocity, dtype=np.float64)
    s.m[:] = density * volume / count
    s.rho[:] = density
    s.h[:] = smoothing_length(s.m, s.rho, eta)
    s.body[:] = body
    return s


def impactor_particles(n_target: int, D_pb: float, d_proj: float, minimum: int = 100) -> int:
    """The paper's impactor resolution: max(minimum, round(N_target (d / D_pb)^3))."""
    return max(int(minimum), int(round(n_target * (d_proj / D_pb) ** 3)))


def impact_scene(D_pb: float, d_proj: float, v_imp: float, phi_deg: float, n_target: int,
                 n_impactor: int | None, density: float, eta: float,
                 impactor_min_particles: int = 100, rotations=None,
                 placement: str = "line_of_centres") -> ParticleState:
    """Target (body 0, at rest) and impactor (body 1) just before contact.

    The impactor's centre is a distance L from the target's such that the outermost target
    and impactor particles are the mean of the two lattice spacings apart, as if the lattices
    continued across the contact: the bodies touch. ``placement``: "line_of_centres" puts it
    at L along (cos phi, sin phi, 0) (module docstring), so the impact parameter is
    L sin phi, larger than the (R + r) sin phi of Eqs. (18)-(19) by about half a target
    lattice spacing times sin phi; "impact_parameter" keeps b = (R + r) sin phi exactly and
    takes the distance along the velocity, at (sqrt(L^2 - b^2), b, 0) (grazing impacts,
    docs/performance.md, "sph: supercatastrophic and grazing impacts").
    ``rotations``: None (lattices aligned with the axes) or a pair of 3x3 rotations of the
    target's and the impactor's lattice (:func:`lattice_rotations`).
    """
    rot_t, rot_p = rotations if rotations is not None else (None, None)
    target = lattice_body(n_target, D_pb, density, eta, body=TARGET, rotation=rot_t)
    if n_impactor is None:
        n_impactor = impactor_particles(target.n, D_pb, d_proj, impactor_min_particles)
    unit = np.array([math.cos(math.radians(phi_deg)), math.sin(math.radians(phi_deg)), 0.0])
    # surface gaps: lattice points lie inside their spheres; close the gap to one spacing
    proj = lattice_body(n_impactor, d_proj, density, eta, body=IMPACTOR, rotation=rot_p)
    if proj.n < IMPACTOR_PARTICLE_FLOOR:  # the lattice nearest to a small count can hold fewer
        raise ValueError(f"the impactor's {n_impactor} particles (scene.n_impactor, scene.impactor_min_particles) give "
                         f"a lattice of {proj.n} for d = {d_proj:g} m; it needs >= {IMPACTOR_PARTICLE_FLOOR}: ask for more")
    t_extent = float((target.x @ unit).max())
    p_extent = float((-(proj.x @ unit)).max())
    spacing_t = float(np.cbrt(_SQRT2 * target.m[0] / density))
    spacing_p = float(np.cbrt(_SQRT2 * proj.m[0] / density))
    L = t_extent + p_extent + 0.5 * (spacing_t + spacing_p)
    if placement == "line_of_centres":
        centre = unit * L
    elif placement == "impact_parameter":
        b = 0.5 * (D_pb + d_proj) * unit[1]
        centre = np.array([math.sqrt(max(L * L - b * b, 0.0)), b, 0.0])
    else:
        raise ValueError(f"scene.placement must be one of line_of_centres, impact_parameter; got {placement!r}")
    proj.x[:] += centre
    proj.v[:] = [-v_imp, 0.0, 0.0]
    return ParticleState.concatenate([target, proj])


def lattice_rotations(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Two uniformly random rotations (target, impactor) drawn from ``seed``.

    An axis-aligned lattice puts the impact plane (z = 0) on a mirror plane of the target's
    lattice and sends the impactor along a close-packed row: a special contact whose coupling
    at N = 1e4 was the lowest of the lattices tried (target kinetic energy 0.054 of the impact
    energy at 1 s, against 0.08-0.12 for other spacings and offsets; docs/fragments.md). A
    random orientation makes that discretisation effect a seed-to-seed scatter instead of a
    bias.
    """
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng([int(seed), 0x1A77])
    r = Rotation.random(2, random_state=rng).as_matrix()
    return r[0], r[1]
