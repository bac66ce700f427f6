"""OpenSPH's merge-or-bounce collision model of the reaccumulation (sph.reaccumulation.collisions, collision_model
"merge_or_bounce"): analytic two-sphere cases (merge below the limit, a bounce above it with the
restitution's energy loss, the spin limit, a receding overlap ignored), the bounce-then-merge
sequence of two spheres falling together, and resume."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sph.handoff import G_SI, Bodies
from sph.reaccumulation.nbody import Reaccumulation, ReaccumulationSettings, _encounter

RHO = 2700.0
BOUNCE = dict(collision_model="merge_or_bounce", ballistic_factor=math.inf, cutoff_radius=1e6)


def sphere_mass(r):
    return 4.0 / 3.0 * math.pi * RHO * r ** 3


def pair(d, u, R=100.0):
    """Two equal spheres at x1 - x2 = d with v1 - v2 = u, centre of mass at rest at the origin."""
    m = sphere_mass(R)
    d, u = np.asarray(d, float), np.asarray(u, float)
    return Bodies(np.array([0.5 * d, -0.5 * d]), np.array([0.5 * u, -0.5 * u]), np.array([m, m]), np.array([R, R]))


def meet(b, settings, dt=1.0, L=((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))):
    return _encounter(b.m[0], tuple(b.x[0]), tuple(b.v[0]), b.r[0], L[0],
                      b.m[1], tuple(b.x[1]), tuple(b.v[1]), b.r[1], L[1], dt, settings)


def test_encounter_merges_below_half_the_escape_speed_and_bounces_above():
    R = 100.0
    m = sphere_mass(R)
    v_esc = math.sqrt(2.0 * G_SI * 2 * m / (2 * R))  # mutual escape speed at contact
    s = ReaccumulationSettings(**BOUNCE)
    # head-on, just touching, closing at 0.49 and 0.51 v_esc (merge_limit 4: the limit is v_esc / 2)
    assert meet(pair([-2 * R, 0, 0], [0.49 * v_esc, 0, 0]), s)[0] == "merge"
    out, (dv1, dv2) = meet(pair([-2 * R, 0, 0], [0.51 * v_esc, 0, 0]), s)
    assert out == "bounce"
    u = 0.51 * v_esc
    # normal relative speed reversed and halved: u' = -0.5 u, shared by the equal masses
    assert dv1 == pytest.approx([-0.75 * u, 0, 0], abs=1e-15)
    assert dv2 == pytest.approx([0.75 * u, 0, 0], abs=1e-15)
    assert meet(pair([-2 * R, 0, 0], [0.51 * v_esc, 0, 0]), ReaccumulationSettings(**BOUNCE, merge_limit=1.0))[0] \
        == "merge"


def test_encounter_keeps_the_tangential_velocity_and_loses_normal_energy():
    """Oblique contact at 45 deg (negligible gravity): with e_n = 0.5, e_t = 1 the normal part of
    u is reversed and halved, the tangential part kept; the kinetic energy of relative motion
    falls by (1 - e_n^2) of its normal share; momentum is conserved."""
    R = 100.0
    s = ReaccumulationSettings(**BOUNCE, G=1e-20)
    d = 2 * R / math.sqrt(2.0)
    b = pair([-d, -d, 0.0], [1.0, 0.0, 0.0])  # touching, line of centres at 45 deg to u
    out, (dv1, dv2) = meet(b, s)
    assert out == "bounce"
    n = np.array([-1.0, -1.0, 0.0]) / math.sqrt(2.0)
    u = b.v[0] - b.v[1]
    u_new = (b.v[0] + dv1) - (b.v[1] + dv2)
    un, ut = u @ n, u - (u @ n) * n
    assert u_new @ n == pytest.approx(-0.5 * un, rel=1e-12)
    assert u_new - (u_new @ n) * n == pytest.approx(ut, abs=1e-14)
    assert b.m[0] * np.asarray(dv1) + b.m[1] * np.asarray(dv2) == pytest.approx(np.zeros(3), abs=1e-3)
    mu = 0.5 * b.m[0]
    ke0, ke1 = 0.5 * mu * u @ u, 0.5 * mu * u_new @ u_new
    assert ke0 - ke1 == pytest.approx(0.5 * mu * (1 - 0.25) * un ** 2, rel=1e-12)


def test_encounter_spin_limit_rejects_a_grazing_merger():
    """A slow grazing contact of two equal spheres (u = 0.4 sqrt(G M / R) at impact parameter
    2R) makes a merger with omega = 0.315 sqrt(G M / R^3) (L = mu b u, I = 0.4 M (2^(1/3) R)^2),
    below breakup (0.707 sqrt(G M / R^3)): it merges with rotation_limit 1, and bounces once
    rotation_limit * omega^2 exceeds the breakup limit (5.05); a head-on one merges whatever the limit."""
    R = 100.0
    m = sphere_mass(R)
    M = 2 * m
    u = 0.4 * math.sqrt(G_SI * M / R)  # 0.4 v_esc: below the merge limit
    graze = pair([-1e-9, -2 * R, 0.0], [u, 0, 0])
    assert meet(graze, ReaccumulationSettings(**BOUNCE))[0] == "merge"
    omega2 = (0.5 * m * 2 * R * u / (0.4 * M * (2 ** (1 / 3) * R) ** 2)) ** 2
    limit = G_SI * M / (2 ** (1 / 3) * R) ** 3 / omega2
    assert limit == pytest.approx(5.05, rel=1e-2)
    assert meet(graze, ReaccumulationSettings(**BOUNCE, rotation_limit=0.99 * limit))[0] == "merge"
    assert meet(graze, ReaccumulationSettings(**BOUNCE, rotation_limit=1.01 * limit))[0] == "bounce"
    assert meet(pair([-2 * R, 0, 0], [u, 0, 0]), ReaccumulationSettings(**BOUNCE, rotation_limit=1e6))[0] == "merge"
    # the merger's angular momentum: mu b u about z (the pair's spins add)
    out, L = meet(graze, ReaccumulationSettings(**BOUNCE), L=((0, 0, 1e9), (0, 0, 2e9)))
    assert L[2] == pytest.approx(0.5 * m * 2 * R * u + 3e9, rel=1e-9)


def test_encounter_ignores_a_receding_overlap():
    s = ReaccumulationSettings(**BOUNCE)
    assert meet(pair([-150.0, 0, 0], [-0.5, 0, 0]), s)[0] == "pass"  # overlapping, separating
    assert meet(pair([-150.0, 0, 0], [0.5, 0, 0]), s)[0] != "pass"  # overlapping, approaching


def test_head_on_bounce_without_gravity_reverses_and_halves_the_speeds():
    """Two spheres closing at 0.2 m/s (G negligible) bounce once, and leave at 0.05 m/s each;
    the receding overlap after the bounce does not bounce them again."""
    R = 100.0
    b = pair([-400.0, 0, 0], [0.2, 0, 0], R)
    s = ReaccumulationSettings(**BOUNCE, G=1e-20, dt=1.0, n_steps=3000)
    res = Reaccumulation(b, s).run()
    assert res.n_bounces == 1 and res.merges["t"].size == 0
    order = np.argsort(res.ids)
    assert res.bodies.v[order][:, 0] == pytest.approx([-0.05, 0.05], rel=1e-9)  # G is 1e-20, not 0
    # they touched after (400 - 200) / 0.2 = 1000 s and then separated at 0.1 m/s
    sep = np.linalg.norm(res.bodies.x[0] - res.bodies.x[1])
    assert sep == pytest.approx(2 * R + 0.1 * (3000 - 1000), abs=0.2 * 2)


def test_spheres_falling_together_bounce_until_slow_enough_to_merge():
    """From rest at 10 R apart, two equal spheres meet at u_0 = v_esc sqrt(1 - 2R/10R); each
    bounce scales the normal speed by e_n and the next contact comes at the same speed (two-body
    energy), so with e_n = 0.9 they bounce ceil(log(0.5 / 0.894) / log(0.9)) = 6 times and then
    merge (below v_esc / 2)."""
    R = 100.0
    b = pair([-10 * R, 0, 0], [0.0, 0, 0], R)
    u0 = math.sqrt(1.0 - 2.0 / 10.0)
    expected = math.ceil(math.log(0.5 / u0) / math.log(0.9))
    assert expected == 6
    s = ReaccumulationSettings(**BOUNCE, restitution_normal=0.9, dt=5.0, n_steps=20000)
    res = Reaccumulation(b, s).run()
    assert res.n_bounces == expected
    assert res.merges["t"].size == 1 and res.stop_reason == "one body left"
    merge_only = Reaccumulation(b, ReaccumulationSettings(ballistic_factor=math.inf, cutoff_radius=1e6, dt=5.0,
                                                          n_steps=20000)).run()
    assert merge_only.n_bounces == 0 and merge_only.merges["t"][0] < res.merges["t"][0]


def test_ballistic_bodies_bounce_too():
    """Two fast (ballistic) bodies meeting head-on at 600 m/s bounce (far above the merge limit)
    and keep their momentum."""
    r = np.array([30.0, 30.0])
    x = np.array([[2000.0, 0.0, 0.0], [4000.0, 0.0, 0.0]])
    v = np.array([[400.0, 0.0, 0.0], [-200.0, 0.0, 0.0]])
    big = np.array([[0.0, 0.0, 0.0]])
    b = Bodies(np.vstack([big, x]), np.vstack([np.zeros((1, 3)), v]),
               np.concatenate([[sphere_mass(500.0)], sphere_mass(r)]), np.concatenate([[500.0], r]))
    s = ReaccumulationSettings(collision_model="merge_or_bounce", dt=0.5, n_steps=40, cutoff_factor=400.0,
                               ballistic_factor=10.0)
    res = Reaccumulation(b, s).run()
    assert res.n_bounces == 1 and res.merges["t"].size == 0
    order = np.argsort(res.ids)
    vx = res.bodies.v[order][1:, 0]
    # equal masses: relative speed 600 -> -300, centre of mass 100 m/s (up to the big body's pull)
    assert vx == pytest.approx([100.0 - 150.0, 100.0 + 150.0], abs=0.05)


def test_resume_is_bit_for_bit_with_bounces(tmp_path):
    from sph.handoff import handoff
    from sph.synthetic import synthetic_breakup

    bodies = handoff(synthetic_breakup(1500, "catastrophic", seed=2, impactor_particles=5)).bodies
    s = ReaccumulationSettings(n_steps=900, checkpoint_interval=1e-9, collision_model="merge_or_bounce")
    full = Reaccumulation(bodies, s).run()
    ckpt = tmp_path / "r.h5"
    Reaccumulation(bodies, s, checkpoint=ckpt).run(stop_after_steps=437)
    resumed = Reaccumulation.resume(ckpt).run()
    assert full.n_bounces > 0 and full.merges["t"].size > 0
    assert resumed.n_bounces == full.n_bounces
    for k in ("x", "v", "m", "r"):
        assert np.array_equal(getattr(full.bodies, k), getattr(resumed.bodies, k)), k
    for k in full.merges:
        assert np.array_equal(full.merges[k], resumed.merges[k]), k


@pytest.mark.parametrize("change, match", [({"collision_model": "stick"}, "collision_model must be one of"),
                                           ({"merge_limit": 0.0}, "merge_limit"),
                                           ({"restitution_normal": 1.5}, "restitution_normal must be in"),
                                           ({"restitution_tangent": -0.1}, "restitution_tangent must be in")])
def test_collision_model_settings_are_checked(change, match):
    with pytest.raises(ValueError, match=match):
        ReaccumulationSettings(**change)
