"""Hard cases of the reaccumulation (issue 12, item 7): the hand-off of a nearly intact target
(one body, no spurious escapers, bit-identical resume) and a bound clump whose outcome must not
depend on the time step or the tree opening angle. The knife-edge clump (zero energy), whose
outcome does, is measured by ``benchmarks/bench_nbody.py knife`` (docs/performance.md)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sph.handoff import G_SI, handoff
from sph.reaccumulation.nbody import Reaccumulation, ReaccumulationSettings
from sph.synthetic import synthetic_breakup, virial_clump


def nearly_intact(n=1500):
    """A cratering state whose fragmented cap is 0.25 R deep (about 2 % of the target), its
    blocks leaving at a few v_esc; the rest is one intact body at rest."""
    return synthetic_breakup(n, "cratering", seed=4, core_distance=0.25, dispersion=0.05)


def test_nearly_intact_target_stays_one_body_and_only_unbound_ejecta_escape(tmp_path):
    st = nearly_intact()
    h = handoff(st)
    core = np.linalg.norm(st.x - np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0]) * 5e3, axis=1) > 0.3 * 5e3
    s = ReaccumulationSettings(n_steps=4000, checkpoint_interval=1e-9)
    res = Reaccumulation(h.bodies, s).run()
    ids, bodies, escaped = res.fragments()
    M = st.m.sum()
    big = int(np.argmax(bodies.m))
    assert bodies.m[big] / M > 0.97  # the intact target and what falls back
    assert len(bodies) > 1 and np.sort(bodies.m)[-2] / M < 0.005  # nothing else of size
    # every hand-off body of the intact core ends in the largest remnant
    from sph.catalog.fragments import _final_owner

    owner = _final_owner(len(h.bodies), res.merges["survivor"], res.merges["absorbed"])
    core_bodies = np.unique(h.particle_body[core])
    assert np.all(owner[core_bodies] == ids[big])
    # an escaper was unbound from the remnant when it left (two-body energy about the remnant)
    e = res.escaped
    assert e["id"].size > 0
    xr, vr, mr = bodies.x[big], bodies.v[big], bodies.m[big]
    for k in range(e["id"].size):
        d = np.linalg.norm(e["x"][k] - (xr - vr * (res.t_end - e["t"][k])))
        u = np.linalg.norm(e["v"][k] - vr)
        assert 0.5 * u * u > G_SI * mr / d
    # bit-identical resume of this scene
    ckpt = tmp_path / "r.h5"
    Reaccumulation(h.bodies, s, checkpoint=ckpt).run(stop_after_steps=1777)
    resumed = Reaccumulation.resume(ckpt).run()
    for k in ("x", "v", "m", "r"):
        assert np.array_equal(getattr(res.bodies, k), getattr(resumed.bodies, k)), k
    for k in res.escaped:
        assert np.array_equal(res.escaped[k], resumed.escaped[k]), k


def test_bound_clump_outcome_does_not_depend_on_dt_or_theta():
    """T/|W| = 0.3: the clump collapses into one body holding most of its mass, whatever the step
    (10-40 s against a crossing time of ~2e4 s) and the opening angle (0.5, 1); mass and volume
    are conserved through every merger. Which few spheres a 100-body clump ejects is chaotic
    (measured: 0.86, 0.94, 0.92 of the mass for the three settings), so the bound is on the
    spread, 0.1, not on equality. (The tree's forces are not pairwise symmetric, so momentum is
    not conserved to rounding here.)"""
    b = virial_clump(100, 0.3, seed=1)
    largest = []
    for dt, theta in ((10.0, 0.5), (40.0, 0.5), (10.0, 1.0)):
        s = ReaccumulationSettings(dt=dt, n_steps=int(1.5e5 / dt), opening_angle=theta, cutoff_radius=4e4)
        _, bodies, _ = Reaccumulation(b, s).run().fragments()
        largest.append(bodies.m.max() / b.total_mass)
        assert bodies.m.sum() == pytest.approx(b.total_mass, rel=1e-14)
        assert np.sum(bodies.r ** 3) == pytest.approx(np.sum(b.r ** 3), rel=1e-13)
    assert min(largest) > 0.8 and max(largest) - min(largest) < 0.1, largest


def test_virial_clump_has_the_requested_energy():
    b = virial_clump(80, 1.0, seed=3)
    iu = np.triu_indices(80, 1)
    W = -np.sum(G_SI * b.m[iu[0]] * b.m[iu[1]] / np.linalg.norm(b.x[iu[0]] - b.x[iu[1]], axis=1))
    T = 0.5 * np.sum(b.m * np.einsum("ij,ij->i", b.v, b.v))
    assert T / abs(W) == pytest.approx(1.0, rel=1e-12)
    d = np.linalg.norm(b.x[iu[0]] - b.x[iu[1]], axis=1)
    assert d.min() > 2.0 * b.r[0]  # no overlapping start
    with pytest.raises(ValueError, match="kinetic_ratio"):
        virial_clump(10, -1.0)
