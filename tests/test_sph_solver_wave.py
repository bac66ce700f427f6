"""Elastic wave speed: a small velocity step in a laterally confined slab of basalt."""
import math

import numpy as np
import pytest

from sph.fragmentation.config import Numerics, Physics
from sph.fragmentation.initial import hcp_box
from sph.fragmentation.integrator import Solver
from sph.fragmentation.materials import basalt
from sph.fragmentation.state import ParticleState


class LateralConfinement:
    """Frictionless walls: no lateral acceleration, i.e. uniaxial strain (a 1D-like bar)."""

    def add_acceleration(self, x, m, h, acc):
        acc[:, 1:] = 0.0

    def potential_energy(self, x, m, h):
        return 0.0


def _front(x, v, level, length):
    """Rightmost position where the binned velocity drops through ``level``."""
    bins = np.arange(0.0, length, length / 80.0)
    idx = np.digitize(x, bins)
    xb = np.array([x[idx == k].mean() for k in np.unique(idx)])
    vb = np.array([v[idx == k].mean() for k in np.unique(idx)])
    k = np.flatnonzero((vb[:-1] >= level) & (vb[1:] < level))[-1]
    return xb[k] + (level - vb[k]) * (xb[k + 1] - xb[k]) / (vb[k + 1] - vb[k])


def test_longitudinal_wave_travels_at_c_l():
    """The front of a 1 m/s velocity step (v0/4 level: half the v0/2 plateau) travels at
    c_l = sqrt((A + 4 mu / 3) / rho0) = 4593 m/s within 3 % between two times.

    Slab 40 x 16 x 16 lattice spacings (15,200 particles); walls keep the strain uniaxial
    so that the front is the P wave of an infinite medium; the measurement uses the core
    (+-1.5 spacings around the axis) away from the free surfaces.
    """
    mat = basalt()
    c_l = mat.longitudinal_sound_speed
    assert c_l == pytest.approx(4593.3, abs=0.1)
    a = 10.0
    L, W, x0 = 40 * a, 16 * a, 8 * a
    pts = hcp_box((L, W, W), a)
    s = ParticleState.empty(len(pts))
    s.x[:] = pts
    s.m[:] = mat.density * a ** 3 / math.sqrt(2.0)
    s.rho[:] = mat.density
    s.h[:] = 1.2 * (a ** 3 / math.sqrt(2.0)) ** (1.0 / 3.0)
    v0 = 1.0
    s.v[:, 0] = np.where(pts[:, 0] < x0, v0, 0.0)
    solver = Solver(s, mat, Physics(fracture=False), Numerics(criteria=("courant",)),
                    accelerations=[LateralConfinement()])
    core = (np.abs(pts[:, 1] - W / 2) < 1.5 * a) & (np.abs(pts[:, 2] - W / 2) < 1.5 * a)
    times = (5 * a / c_l, (L - x0 - 5 * a) / c_l)
    fronts = []
    for t in times:
        solver.run(t)
        st = solver.state()
        fronts.append(_front(st.x[core, 0], st.v[core, 0], v0 / 4, L))
    speed = (fronts[1] - fronts[0]) / (times[1] - times[0])
    assert speed == pytest.approx(c_l, rel=0.03)
    # and a purely elastic, tiny-amplitude wave: nothing yielded or compressed much
    assert np.abs(st.rho / mat.density - 1.0).max() < 1e-3
