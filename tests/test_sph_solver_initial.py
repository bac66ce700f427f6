import math

import numpy as np
import pytest

from sph.fragmentation.initial import hcp_sphere, impact_scene, impactor_particles, lattice_body
from sph.fragmentation.neighbours import find_neighbours
from sph.fragmentation.state import IMPACTOR, TARGET


@pytest.mark.parametrize("n", [200, 1000, 10_000])
def test_hcp_sphere_matches_the_request_and_is_close_packed(n):
    pts, a = hcp_sphere(n, 5e3)
    assert abs(len(pts) - n) <= 0.03 * n
    assert np.linalg.norm(pts, axis=1).max() <= 5e3
    # nearest-neighbour distance is the spacing everywhere (12 of them inside)
    off, idx = find_neighbours(pts, np.full(len(pts), 0.51 * a))
    d = np.linalg.norm(pts[idx] - np.repeat(pts, np.diff(off), axis=0), axis=1)
    assert d.min() == pytest.approx(a, rel=1e-9)
    assert np.diff(off).max() == 12


def test_body_mass_density_and_smoothing_length():
    b = lattice_body(3000, 1e4, 2700.0, 1.2)
    assert b.m.sum() == pytest.approx(2700.0 * math.pi / 6 * 1e12, rel=1e-12)
    np.testing.assert_allclose(b.h, 1.2 * np.cbrt(b.m / 2700.0))
    assert np.all(b.rho == 2700.0) and np.all(b.u == 0.0) and np.all(b.damage == 0.0)


def test_impactor_resolution_follows_the_paper():
    # 1e5 target particles: 0.293 km -> 100 (the floor), 1.848 km -> 631
    assert impactor_particles(100_000, 1e4, 293.0) == 100
    assert impactor_particles(100_000, 1e4, 1848.0) == 631


def test_impactor_touches_the_target_at_the_impact_angle():
    phi = 30.0
    s = impact_scene(1e4, 1e3, 5e3, phi, 3000, None, 2700.0, 1.2)
    tgt, imp = s.body == TARGET, s.body == IMPACTOR
    assert imp.sum() >= 100
    np.testing.assert_array_equal(s.v[tgt], 0.0)
    np.testing.assert_array_equal(s.v[imp], [[-5e3, 0.0, 0.0]] * int(imp.sum()))
    c = s.x[imp].mean(axis=0)
    assert math.degrees(math.atan2(c[1], c[0])) == pytest.approx(phi, abs=0.5)
    # touching: the closest particles of the two bodies are about one lattice spacing apart
    gap = np.min(np.linalg.norm(s.x[tgt][:, None, :] - s.x[imp][None, ::7, :], axis=2))
    a_t = np.cbrt(math.sqrt(2) * s.m[tgt][0] / 2700.0)
    assert 0.3 * a_t < gap < 1.2 * a_t
    # and the centres are about R + r apart (lattice surfaces lie within half a spacing)
    assert 5.5e3 - 0.1 * a_t < np.linalg.norm(c) < 5.5e3 + 0.5 * a_t
