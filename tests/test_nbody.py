"""Reaccumulation on REBOUND (Section 2.3): contact time, conservation across every merger,
collapse of a cold cloud, escapers, ballistic fast bodies, checkpoints and resume."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from sph.catalog.fragments import _final_owner
from sph.handoff import G_SI, Bodies, merge_contacts
from sph.reaccumulation.nbody import Reaccumulation, ReaccumulationSettings

RHO = 2700.0


def sphere_mass(r):
    return 4.0 / 3.0 * math.pi * RHO * r ** 3


def budget(result):
    """Mass, momentum and sum r^3 of everything: bodies left plus the escaped table."""
    b, e = result.bodies, result.escaped
    m = np.concatenate([b.m, e["m"]])
    v = np.concatenate([b.v, e["v"]])
    r = np.concatenate([b.r, e["r"]])
    return m.sum(), (m[:, None] * v).sum(0), np.sum(r ** 3)


def test_two_spheres_merge_at_the_analytic_contact_time():
    R = 100.0
    m = sphere_mass(R)
    x0, v0 = 300.0, 0.05  # centres 600 m apart, closing at 0.1 m/s
    b = Bodies(np.array([[-x0, 0, 0], [x0, 0, 0]]), np.array([[v0, 0, 0], [-v0, 0, 0]]), np.array([m, m]),
               np.array([R, R]))
    dt = 1.0
    res = Reaccumulation(b, ReaccumulationSettings(dt=dt, n_steps=20000)).run()
    # radial two-body infall from 2 x0 to contact at 2R: t = int dr / sqrt(2 (E + mu / r))
    mu, E = G_SI * 2 * m, 0.5 * (2 * v0) ** 2 - G_SI * 2 * m / (2 * x0)
    t_contact = quad(lambda r: 1.0 / math.sqrt(2.0 * (E + mu / r)), 2 * R, 2 * x0)[0]
    assert res.merges["t"].size == 1
    t_merge = float(res.merges["t"][0])
    # the linetree search finds the contact in the step during which it happens
    assert t_contact - 1e-6 <= t_merge <= t_contact + dt, (t_contact, t_merge)
    assert res.stop_reason == "one body left"
    assert res.bodies.m[0] == pytest.approx(2 * m, rel=1e-15)
    assert res.bodies.r[0] == pytest.approx(R * 2 ** (1 / 3), rel=1e-14)
    assert np.linalg.norm(res.bodies.v[0]) < 1e-15 * v0 * 1e3
    assert np.linalg.norm(res.bodies.x[0]) < 1e-9


def exempt_pair_and_a_third_body(v_c=0.5):
    """A and B overlap at the start and separate at 1 m/s (unbound: G is tiny), so they pass;
    C comes at A from the side at v_c and touches it (true radii) at t = 100 s."""
    r = np.array([100.0, 100.0, 150.0])
    x = np.array([[0.0, 0.0, 0.0], [180.0, 0.0, 0.0], [0.0, 250.0 + v_c * 100.0, 0.0]])
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, -v_c, 0.0]])
    return Bodies(x, v, sphere_mass(r), r)


@pytest.mark.parametrize("rule", ["mutual", "bound"])
def test_an_exempt_body_still_merges_at_first_contact(rule):
    """Pairs overlapping at the start pass through each other; every other contact merges, at
    its analytic time (the collision radius of a body in a passing pair must not delay it)."""
    b = exempt_pair_and_a_third_body()
    s = ReaccumulationSettings(dt=1.0, n_steps=400, G=1e-20, contact_rule=rule, cutoff_radius=1e5,
                               ballistic_factor=math.inf)
    res = Reaccumulation(b, s).run()
    assert res.merges["t"].size == 1
    assert {int(res.merges["survivor"][0]), int(res.merges["absorbed"][0])} == {0, 2}
    t_contact = 100.0  # C's centre starts 100 s x v_c beyond contact at r_A + r_C = 250 m
    assert t_contact - 1e-6 <= res.merges["t"][0] <= t_contact + s.dt
    assert len(res.bodies) == 2  # A+C and B, which kept passing


def test_resume_is_bit_for_bit_with_exempt_pairs(tmp_path):
    """Real-SPH-like start: a damaged lattice whose neighbours overlap and move apart."""
    from sph.synthetic import hcp_sphere

    rng = np.random.default_rng(3)
    x = hcp_sphere(400, 1000.0)
    a = np.min(np.linalg.norm(x[1:] - x[0], axis=1))
    r = np.full(len(x), 0.55 * a)
    v = 0.3 * x / 1000.0 + rng.normal(scale=0.3, size=x.shape)  # expanding, with a jitter
    b = Bodies(x, v, sphere_mass(r), r)
    s = ReaccumulationSettings(dt=5.0, n_steps=300, checkpoint_interval=1e-9)
    probe = Reaccumulation(b, s)
    probe.run(stop_after_steps=0)
    assert probe._exempt[0].size > 500  # most lattice contacts are exempt
    full = Reaccumulation(b, s).run()
    ckpt = tmp_path / "r.h5"
    Reaccumulation(b, s, checkpoint=ckpt).run(stop_after_steps=133)
    resumed = Reaccumulation.resume(ckpt).run()
    assert full.merges["t"].size > 0
    for k in ("x", "v", "m", "r"):
        assert np.array_equal(getattr(full.bodies, k), getattr(resumed.bodies, k)), k
    for k in full.merges:
        assert np.array_equal(full.merges[k], resumed.merges[k]), k


def random_cloud(n, seed, speed, radius_fraction=0.02, extent=2e3):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-extent, extent, size=(n, 3))
    r = rng.uniform(0.5, 1.5, n) * radius_fraction * extent
    v = rng.normal(size=(n, 3)) * speed
    b = Bodies(x, v, sphere_mass(r), r)
    return merge_contacts(b, "overlap")[0]  # no overlapping start


@pytest.mark.parametrize("ballistic", [math.inf, 30.0])
def test_every_merger_conserves_mass_momentum_volume(ballistic):
    """Negligible gravity, so only mergers change anything; with ballistic_factor 30 every
    outgoing body is 'fast' (v_esc ~ 0) and flies ballistically: mergers then happen between
    ballistic bodies, between ballistic and REBOUND bodies and inside REBOUND."""
    b = random_cloud(300, 1, 1.0, radius_fraction=0.04)
    M0, P0, V0 = b.total_mass, b.momentum, np.sum(b.r ** 3)
    s = ReaccumulationSettings(dt=2.0, n_steps=800, G=1e-30, cutoff_radius=1e5, ballistic_factor=ballistic,
                               contact_rule="overlap")
    res = Reaccumulation(b, s).run()
    assert res.merges["t"].size > 30
    M1, P1, V1 = budget(res)
    p_scale = np.sum(b.m * np.linalg.norm(b.v, axis=1))
    assert M1 == pytest.approx(M0, rel=1e-14)
    assert np.linalg.norm(P1 - P0) < 1e-13 * p_scale
    assert V1 == pytest.approx(V0, rel=1e-13)
    if ballistic < math.inf:
        assert res.history["n_ballistic"][1] > 50 and res.history["n_rebound"][1] > 50


def test_cold_cloud_collapses_to_one_body():
    rng = np.random.default_rng(5)
    n, R_cloud = 60, 2000.0
    x = rng.normal(size=(n, 3))
    x *= (R_cloud * rng.random(n) ** (1 / 3) / np.linalg.norm(x, axis=1))[:, None]
    r = np.full(n, 150.0)
    b = merge_contacts(Bodies(x, np.zeros((n, 3)), sphere_mass(r), r), "overlap")[0]
    com = b.barycentre()[0]
    rho_mean = b.total_mass / (4 / 3 * math.pi * R_cloud ** 3)
    t_ff = math.sqrt(3 * math.pi / (32 * G_SI * rho_mean))
    s = ReaccumulationSettings(dt=20.0, n_steps=int(4 * t_ff / 20.0))
    res = Reaccumulation(b, s).run()
    assert res.stop_reason == "one body left"
    assert res.t_end < 2.5 * t_ff
    assert res.escaped["id"].size == 0
    assert res.bodies.m[0] == pytest.approx(b.total_mass, rel=1e-14)
    assert res.bodies.r[0] ** 3 == pytest.approx(np.sum(b.r ** 3), rel=1e-13)
    assert np.linalg.norm(res.bodies.x[0] - com) < 0.05 * R_cloud


def test_escaped_bodies_are_all_accounted_for():
    rng = np.random.default_rng(11)
    n = 200
    x = rng.normal(size=(n, 3)) * 1500.0
    r = np.full(n, 60.0)
    m = sphere_mass(r)
    M = m.sum()
    v_esc = math.sqrt(2 * G_SI * M / 1500.0)
    v = x / 1500.0 * v_esc * rng.uniform(0.3, 2.0, n)[:, None]  # explosion: part bound, part not
    b = merge_contacts(Bodies(x, v, m, r), "overlap")[0]
    s = ReaccumulationSettings(dt=20.0, n_steps=3000, cutoff_factor=5.0)
    res = Reaccumulation(b, s).run()
    e = res.escaped
    assert e["id"].size > 10 and len(res.bodies) >= 1
    M1, _, V1 = budget(res)
    assert M1 == pytest.approx(b.total_mass, rel=1e-14)
    assert V1 == pytest.approx(np.sum(b.r ** 3), rel=1e-13)
    # every body is either left, escaped, or merged into exactly one of those
    owner = _final_owner(len(b), res.merges["survivor"], res.merges["absorbed"])
    finals = set(res.ids.tolist()) | set(e["id"].tolist())
    assert set(owner.tolist()) == finals
    assert len(finals) == len(res.bodies) + e["id"].size
    # escapers left beyond the cut-off radius (from the cloud's barycentre), in time order
    assert np.all(e["distance"] > res.cutoff_radius)
    assert np.all(np.diff(e["t"]) >= 0) and e["t"][-1] <= res.t_end


def test_fast_bodies_fly_ballistically_and_still_collide():
    """Two outgoing 300 m/s bodies (~100 v_esc) leave REBOUND; one is aimed at a body, one misses."""
    R = 500.0
    big = sphere_mass(R)
    x = np.array([[0.0, 0.0, 0.0], [6000.0, 0.0, 0.0], [3500.0, 0.0, 0.0], [3000.0, 3000.0, 0.0]])
    v = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [300.0, 0.0, 0.0], [0.0, 300.0, 0.0]])
    r = np.array([R, R, 30.0, 30.0])
    b = Bodies(x, v, np.array([big, big, sphere_mass(30.0), sphere_mass(30.0)]), r)
    M0, P0 = b.total_mass, b.momentum
    s = ReaccumulationSettings(dt=5.0, n_steps=400, cutoff_factor=40.0)
    run = Reaccumulation(b, s)
    res = run.run()
    assert max(res.history["n_ballistic"]) == 2
    # body 2 hit body 1 (ballistic -> REBOUND merger), body 3 escaped
    assert (1, 2) in set(zip(res.merges["survivor"].tolist(), res.merges["absorbed"].tolist()))
    assert 3 in res.escaped["id"].tolist()
    M1, P1, _ = budget(res)
    assert M1 == pytest.approx(M0, rel=1e-14)


def test_checkpoint_resume_is_bit_for_bit(tmp_path):
    from sph.handoff import handoff
    from sph.synthetic import synthetic_breakup

    st = synthetic_breakup(1500, "catastrophic", seed=2, impactor_particles=5)
    bodies = handoff(st).bodies
    s = ReaccumulationSettings(n_steps=900, checkpoint_interval=1e-9)
    full = Reaccumulation(bodies, s).run()
    ckpt = tmp_path / "r.h5"
    part = Reaccumulation(bodies, s, checkpoint=ckpt).run(stop_after_steps=437)  # killed at step 437
    assert part.stop_reason == "interrupted"
    resumed = Reaccumulation.resume(ckpt).run()
    assert full.merges["t"].size > 0 and full.escaped["id"].size > 0
    for k in ("x", "v", "m", "r"):
        assert np.array_equal(getattr(full.bodies, k), getattr(resumed.bodies, k)), k
    assert np.array_equal(full.ids, resumed.ids)
    for k in full.merges:
        assert np.array_equal(full.merges[k], resumed.merges[k]), k
    for k in full.escaped:
        assert np.array_equal(full.escaped[k], resumed.escaped[k]), k
    assert resumed.t_end == full.t_end and resumed.steps == full.steps
    with pytest.raises(ValueError, match="settings differ"):
        Reaccumulation.resume(ckpt, ReaccumulationSettings(n_steps=901))


def test_tree_box_grows_for_a_bound_body_on_a_wide_orbit():
    R = 1000.0
    M = sphere_mass(R)
    d = 9000.0
    v = 0.999 * math.sqrt(2 * G_SI * M / d)  # bound, apocentre far beyond the initial box
    b = Bodies(np.array([[0.0, 0, 0], [d, 0, 0]]), np.array([[0.0, 0, 0], [v, 0, 0]]),
               np.array([M, 1e6]), np.array([R, 1.0]))
    s = ReaccumulationSettings(dt=50.0, n_steps=4000, cutoff_radius=1e4)
    run = Reaccumulation(b, s)
    res = run.run()
    assert res.escaped["id"].size == 0 and len(res.bodies) == 2
    assert run.root_size > 4 * 1.05 * 1e4
    assert np.max(np.abs(res.bodies.x)) > 2e4


def test_divergence_stops_with_a_diagnosis():
    b = random_cloud(20, 3, 0.1)
    run = Reaccumulation(b, ReaccumulationSettings(n_steps=100))
    run._build(np.arange(len(b)), b.x, b.v, b.m, b.r)
    run._raw[7, 3] = np.nan
    run.checked_step = 0
    run.step = 10
    with pytest.raises(FloatingPointError, match="body id 7"):
        run._check()


def test_shortcuts_and_settings():
    s = ReaccumulationSettings(dt=5.0, dt_max=40.0, dt_growth_time=100.0)
    assert s.step_at(50.0) == 5.0 and s.step_at(400.0) == 20.0 and s.step_at(1e5) == 40.0
    assert ReaccumulationSettings().duration == 250_000.0
    b = random_cloud(30, 4, 0.01)
    res = Reaccumulation(b, ReaccumulationSettings(n_steps=50_000, quiet_time=2000.0)).run()
    assert res.stop_reason in ("merging ceased", "one body left")
    assert res.t_end < 250_000.0
    for bad, name in ((dict(dt=0.0), "dt"), (dict(n_steps=0), "n_steps"), (dict(dt_max=1.0), "dt_max"),
                      (dict(contact_rule="x"), "contact_rule"), (dict(ballistic_factor=0.5), "ballistic_factor")):
        with pytest.raises(ValueError, match=name):
            ReaccumulationSettings(**bad)
