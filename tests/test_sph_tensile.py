"""Tensile instability (issue 12, item 5): a stretched elastic body must not clump into particle
pairs. The detector (sph.handoff.diagnostics.pairing), a spinning elastic sphere whose interior holds a
tension of about 1 GPa (pairs form without a remedy, none with Monaghan's artificial stress), and
the remedy's cost on an analytic solution (the breathing mode of a free elastic sphere)."""
import dataclasses
import math

import numpy as np
import pytest
from scipy import optimize
from scipy.spatial import cKDTree

from sph.fragmentation.config import Numerics, Physics
from sph.handoff.diagnostics import pairing
from sph.fragmentation.initial import hcp_sphere, lattice_body
from sph.fragmentation.integrator import Solver
from sph.fragmentation.materials import basalt
from sph.fragmentation.state import ParticleState

R = 1000.0


def test_pairing_counts_both_particles_of_each_close_pair():
    pts, a = hcp_sphere(2000, R)
    s = ParticleState.empty(len(pts))
    s.x[:] = pts
    s.m[:] = 2700.0 * a ** 3 / math.sqrt(2.0)   # the HCP cell volume: spacing a
    s.rho[:] = 2700.0
    clean = pairing(s)
    assert clean["fraction"] == 0.0 and clean["min_ratio"] == pytest.approx(1.0, rel=1e-9)
    # move 12 particles, far from each other, to 0.3 a from their nearest neighbour
    tree = cKDTree(pts)
    chosen, taken = [], np.zeros(len(pts), bool)
    for i in range(len(pts)):
        near = tree.query_ball_point(pts[i], 2.5 * a)
        if not taken[near].any():
            chosen.append(i)
            taken[near] = True
        if len(chosen) == 12:
            break
    assert len(chosen) == 12
    for i in chosen:
        _, (_, j) = tree.query(pts[i], k=2)
        s.x[i] = pts[j] + 0.3 * (pts[i] - pts[j])
    got = pairing(s)
    assert got["paired"] == 24 and got["fraction"] == pytest.approx(24 / len(pts))
    assert got["min_ratio"] == pytest.approx(0.3, rel=1e-9)
    assert pairing(s, threshold=0.25)["paired"] == 0
    with pytest.raises(ValueError, match="threshold must be in"):
        pairing(s, threshold=0.0)


def _spinning(epsilon, t_end=6.0):
    """1000 particles of elastic basalt (yield stress 1e13 Pa, no fracture), radius 1 km, spinning
    at 1500 m/s at the equator: about 28 sound-crossing times of tension near 1 GPa."""
    mat = dataclasses.replace(basalt(), elasticity_limit=1e13)
    s = lattice_body(1000, 2 * R, mat.density, 1.2)
    _, a = hcp_sphere(1000, R)
    s.x[:] += np.random.default_rng(1).normal(0.0, 0.01 * a, s.x.shape)  # seed the instability
    s.v[:, 0] = -1.5 * s.x[:, 1]
    s.v[:, 1] = 1.5 * s.x[:, 0]
    solver = Solver(s, mat, Physics(fracture=False), Numerics(artificial_stress=epsilon))
    solver.run(t_end)
    st = solver.state()
    core = np.linalg.norm(st.x - st.x.mean(0), axis=1) < 0.5 * R
    return st, float(st.p[core].mean()), (solver.total_energy() - solver.energy0) / abs(solver.energy0)


def test_spinning_elastic_body_pairs_without_artificial_stress_and_not_with_it():
    st, p_core, de = _spinning(0.0)
    plain = pairing(st)
    assert plain["fraction"] > 0.1 and plain["min_ratio"] < 0.2   # measured 0.177 and 0.075
    assert p_core > -0.5e9                                         # the tension is lost (measured -0.25 GPa)
    st, p_core, de_as = _spinning(0.1)
    fixed = pairing(st)
    assert fixed["fraction"] == 0.0 and fixed["min_ratio"] > 0.9   # measured 0.936
    assert p_core < -1.0e9                                         # it keeps its tension (measured -1.23 GPa)
    assert abs(de) < 1e-3 and abs(de_as) < 1e-3                    # measured 2.0e-4 and 2.4e-4


def _breathing_period(epsilon):
    """Period of the radial mode of a free elastic sphere (1000 particles, surface speed 50 m/s)."""
    mat = basalt()
    s = lattice_body(1000, 2 * R, mat.density, 1.2)
    s.v[:] = s.x * (50.0 / R)
    solver = Solver(s, mat, Physics(fracture=False), Numerics(artificial_stress=epsilon))
    T = R / mat.longitudinal_sound_speed
    t, r = [], []
    for k in range(1, 61):
        solver.run(0.1 * k * T)
        st = solver.state()
        t.append(st.t)
        r.append(np.sqrt(np.mean(np.sum((st.x - st.x.mean(0)) ** 2, axis=1))))
    (_, _, w, _), _ = optimize.curve_fit(lambda t, a, b, w, p: a + b * np.sin(w * t + p), np.array(t),
                                         np.array(r) / r[0], p0=(1.0, 0.003, 2.4 / T, 0.0))
    return 2 * math.pi / w


def test_breathing_mode_against_lamb_and_the_cost_of_the_remedy():
    """Lamb's radial mode of a free sphere: xi cot xi = 1 - (c_l/c_s)^2 xi^2 / 4, omega = xi c_l / R."""
    mat = basalt()
    k = mat.longitudinal_sound_speed ** 2 * mat.density / mat.shear_modulus
    xi = optimize.brentq(lambda x: x / math.tan(x) - (1.0 - k * x * x / 4.0), 0.5, 3.1)
    exact = 2 * math.pi * R / (xi * mat.longitudinal_sound_speed)
    plain, remedied = _breathing_period(0.0), _breathing_period(0.1)
    assert plain == pytest.approx(exact, rel=0.06)      # measured +4.7 % at R = 5.6 spacings
    assert remedied == pytest.approx(exact, rel=0.08)   # measured +6.4 %: the remedy softens tension
    assert remedied > plain


def test_artificial_stress_is_validated():
    with pytest.raises(ValueError, match=r"numerics.artificial_stress must be in \[0, 1\]"):
        Numerics(artificial_stress=-0.1)
    with pytest.raises(ValueError, match=r"numerics.artificial_stress must be in \[0, 1\]"):
        Numerics(artificial_stress=float("nan"))
    assert Numerics().artificial_stress == 0.0   # off by default: the paper's scheme
