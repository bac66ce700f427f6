"""Hand-off (Section 2.2): Eq. (12) spheres, barycentric frame, vapour, conditions, and the
one-pass contact merging checked against REBOUND merging the same contacts pair by pair."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from sph.handoff import (G_SI, Bodies, HandoffSettings, HandoffWarning, contact_pairs, handoff, merge_contacts,
                         read_handoff, sphere_radius, write_handoff)
from sph.fragmentation.state import IMPACTOR, TARGET, ParticleState


def lattice(n, spacing=1.0, origin=(0.0, 0.0, 0.0)):
    g = np.arange(n) * spacing
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return pts - pts.mean(0) + np.asarray(origin, float)


def state_from(x, v, m, rho, *, u=None, p=None, damage=1.0, body=None, t=10.0, cs=3000.0):
    s = ParticleState.empty(len(m), t=t)
    s.x[:], s.v[:], s.m[:], s.rho[:] = x, v, m, rho
    s.u[:] = 0.0 if u is None else u
    s.p[:] = 0.0 if p is None else p
    s.cs[:] = cs
    s.damage[:] = damage
    s.body[:] = TARGET if body is None else body
    s.h[:] = 1.0
    return s


def conserved(b: Bodies):
    return b.total_mass, b.momentum, float(np.sum(b.r ** 3)), (b.m[:, None] * b.x).sum(0)


def test_sphere_radius_is_eq12():
    m, rho = 4.0 / 3.0 * math.pi * 2700.0 * 250.0 ** 3, 2700.0
    assert sphere_radius(m, rho) == pytest.approx(250.0, rel=1e-14)
    assert np.allclose(sphere_radius([1.0, 8.0], [1.0, 1.0]), np.cbrt(3 / (4 * np.pi)) * np.array([1.0, 2.0]))


def test_handoff_frame_vapour_and_conservation():
    rng = np.random.default_rng(3)
    n = 400
    x = rng.normal(size=(n, 3)) * 5e3
    v = rng.normal(size=(n, 3)) * 20.0 + [3.0, -1.0, 2.0]
    m = rng.uniform(1e11, 3e11, n)
    rho = rng.uniform(2000.0, 2800.0, n)
    u = np.zeros(n)
    u[:7] = 5e7  # above u_cv = 1.82e7 J/kg: vapour
    body = np.where(np.arange(n) < 30, IMPACTOR, TARGET)
    st = state_from(x, v, m, rho, u=u, body=body)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HandoffWarning)
        h = handoff(st, HandoffSettings(merge_contacts=False))
    cond = u <= 1.82e7
    # vapour booked apart, nothing dropped
    assert h.vapour.index.tolist() == list(range(7))
    assert h.vapour.total_mass + h.bodies.total_mass == pytest.approx(m.sum(), rel=1e-14)
    assert np.all(h.particle_body[:7] == -1) and np.all(h.particle_body[7:] >= 0)
    # Eq. 12 radii: the spheres' volume is sum m/rho
    assert np.sum(4 / 3 * np.pi * h.bodies.r ** 3) == pytest.approx(np.sum(m[cond] / rho[cond]), rel=1e-13)
    # barycentric frame of the condensed particles: momentum and centre of mass zero
    p_scale = np.sum(m[cond] * np.linalg.norm(v[cond], axis=1))
    assert np.linalg.norm(h.bodies.momentum) < 1e-14 * p_scale
    assert np.linalg.norm(h.bodies.barycentre()[0]) < 1e-12 * 5e3
    # the frame shift restores the SPH frame exactly
    assert np.allclose(h.bodies.v + h.frame_v, v[cond], rtol=0, atol=1e-12)
    assert np.allclose(h.vapour.v + h.frame_v, v[:7], rtol=0, atol=1e-12)


def test_handoff_file_round_trip(tmp_path):
    st = state_from(lattice(4, 100.0), np.zeros((64, 3)), np.full(64, 1e12), np.full(64, 2700.0))
    h = handoff(st)
    write_handoff(tmp_path / "h.h5", h)
    g = read_handoff(tmp_path / "h.h5")
    for k in ("x", "v", "m", "r"):
        assert np.array_equal(getattr(g.bodies, k), getattr(h.bodies, k))
    assert np.array_equal(g.particle_body, h.particle_body)
    assert [c.satisfied for c in g.conditions] == [c.satisfied for c in h.conditions]


def test_conditions_reported_and_warned():
    x = lattice(5, 400.0)
    n = len(x)
    m = np.full(n, 2700.0 * 400.0 ** 3 / math.sqrt(2))
    # t = 1 s < 2 D/c_s; pressure of 1 GPa everywhere (|P|/(rho c) = 123 m/s >> 0.1 v_esc)
    st = state_from(x, np.zeros((n, 3)), m, np.full(n, 2700.0), p=np.full(n, 1e9), damage=0.5, t=1.0)
    prev = st.copy()
    prev.t, prev.damage[:] = 0.5, 0.3
    with pytest.warns(HandoffWarning) as record:
        h = handoff(st, previous=prev)
    text = " ".join(str(r.message) for r in record)
    assert "sound crossing" in text and "pressure relaxed" in text and "damage saturated" in text
    c = {c.name: c for c in h.conditions}
    assert c["sound crossing"].satisfied is False and c["sound crossing"].threshold == pytest.approx(
        2 * h.parent["D_pb"] / 3000.0)
    assert c["pressure relaxed"].satisfied is False
    assert c["pressure relaxed"].value == pytest.approx(1e9 / (2700.0 * 3000.0))
    # damage grew 0.2 in 0.5 s: over another t = 1 s that is 0.4 > 0.01
    assert c["damage saturated"].satisfied is False and c["damage saturated"].value == pytest.approx(0.4)
    assert c["before gravity matters"].satisfied is True
    # relaxed, late, fully damaged: no warning at all
    ok = state_from(x, np.zeros((n, 3)), m, np.full(n, 2700.0), t=10.0, cs=3000.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", HandoffWarning)
        h2 = handoff(ok)
    assert all(c.satisfied for c in h2.conditions)
    # tension: D = 0.5 halves it, a fully damaged body in tension exerts none
    for d, expected in ((0.5, 0.5e9), (1.0, 0.0)):
        ten = state_from(x, np.zeros((n, 3)), m, np.full(n, 2700.0), p=np.full(n, -1e9), damage=d, t=10.0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", HandoffWarning)
            c = {c.name: c for c in handoff(ten).conditions}
        assert c["pressure relaxed"].value == pytest.approx(expected / (2700.0 * 3000.0), abs=1e-12)


def test_bad_input_names_the_problem():
    st = state_from(lattice(3, 100.0), np.zeros((27, 3)), np.full(27, 1e12), np.full(27, 2700.0))
    st.v[5, 1] = np.nan
    with pytest.raises(ValueError, match="particle 5"):
        handoff(st)
    with pytest.raises(ValueError, match="frame"):
        HandoffSettings(frame="lab")
    with pytest.raises(ValueError, match="contact_rule"):
        HandoffSettings(contact_rule="touching")
    with pytest.raises(ValueError, match="vaporisation_energy"):
        HandoffSettings(vaporisation_energy=-1.0)
    b = Bodies(st.x, np.zeros((27, 3)), st.m, np.full(27, 60.0))
    with pytest.raises(ValueError, match="active must hold one bool per body"):
        contact_pairs(b, "overlap", active=np.ones(26, bool))
    # active limits the search to pairs with an active body
    ei, ej = contact_pairs(b, "overlap")
    act = np.zeros(27, bool)
    act[13] = True
    ai, aj = contact_pairs(b, "overlap", active=act)
    both = (ei == 13) | (ej == 13)
    assert ai.size == np.count_nonzero(both) > 0
    assert set(zip(ai.tolist(), aj.tolist())) == set(zip(ei[both].tolist(), ej[both].tolist()))


# ---------------------------------------------------------------------------------------------
# Contact merging


def test_intact_lattice_body_merges_to_one_and_conserves():
    x = lattice(6)
    v = np.tile([1.5, -0.5, 0.25], (len(x), 1))
    b = Bodies(x, v, np.linspace(1.0, 2.0, len(x)), np.full(len(x), 0.5525))
    ei, ej = contact_pairs(b, "overlap")
    assert ei.size == 3 * 5 * 36  # nearest neighbours of a 6^3 cube (2r = 1.105 spacing)
    out, label, rounds = merge_contacts(b)
    assert len(out) == 1 and rounds == 1 and np.all(label == 0)
    M0, P0, V0, X0 = conserved(b)
    M1, P1, V1, X1 = conserved(out)
    assert M1 == pytest.approx(M0, rel=1e-15)
    assert np.allclose(P1, P0, rtol=1e-14)
    assert V1 == pytest.approx(V0, rel=1e-14)
    assert np.allclose(X1, X0, rtol=1e-14, atol=1e-13)


def cluster_scene(growth=False):
    """Lattice clusters (spacing 1, radius 0.55): far apart, touching and approaching, touching
    and separating fast, alone; with ``growth`` also a cluster that only touches A once both
    have merged (radii 1.65 and 1.1 with centres 2.7 apart)."""
    r = 0.55
    parts = []
    parts.append((lattice(3), (0.0, 0.0, 0.0)))                           # A: 27 particles
    if growth:
        parts.append((lattice(2, origin=(2.7, 0.0, 0.0)), (0.0, 0.0, 0.0)))  # B
    parts.append((lattice(2, origin=(20.0, 0.0, 0.0)), (0.0, 0.0, 0.0)))  # C, D: touching, approaching
    parts.append((lattice(2, origin=(22.05, 0.0, 0.0)), (-0.3, 0.0, 0.0)))
    parts.append((lattice(2, origin=(0.0, 20.0, 0.0)), (0.0, 0.0, 0.0)))  # E, F: touching, separating fast
    parts.append((lattice(2, origin=(2.05, 20.0, 0.0)), (5.0, 0.0, 0.0)))
    parts.append((np.array([[0.0, -20.0, 0.0]]), (0.1, 0.0, 0.0)))        # G: alone
    x = np.concatenate([p for p, _ in parts])
    v = np.concatenate([np.tile(u, (len(p), 1)) for p, u in parts])
    m = np.linspace(1.0, 3.0, len(x))
    return Bodies(x, v, m, np.full(len(x), r))


def _sorted(b: Bodies):
    o = np.lexsort((b.x[:, 1], b.x[:, 0], -b.m))
    return b.subset(o)


def _rebound_builtin_merge(b: Bodies, dt=1e-6, steps=60):
    """REBOUND itself (linetree search, built-in perfect merging) on the overlapping start."""
    import rebound

    sim = rebound.Simulation()
    sim.G = 1e-30
    sim.integrator = "leapfrog"
    sim.gravity = "tree"
    sim.collision = "linetree"
    sim.root_size = 1e3
    sim.collision_resolve = "merge"
    for i in range(len(b)):
        sim.add(m=b.m[i], r=b.r[i], x=b.x[i, 0], y=b.x[i, 1], z=b.x[i, 2], vx=b.v[i, 0], vy=b.v[i, 1], vz=b.v[i, 2])
    sim.dt = dt
    for _ in range(steps):
        sim.steps(1)
    n = sim.N
    x, v, m, r = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n), np.zeros(n)
    sim.serialize_particle_data(xyz=x, vxvyvz=v, m=m, r=r)
    return Bodies(x, v, m, r), steps * dt


def _same_bodies(ours, theirs, elapsed):
    o, t = _sorted(ours), _sorted(theirs)
    assert np.allclose(o.m, t.m, rtol=1e-13)
    assert np.allclose(o.r, t.r, rtol=1e-13)
    assert np.allclose(o.v, t.v, rtol=1e-12, atol=1e-14)
    # REBOUND's bodies moved for `elapsed` seconds at most 5 m/s
    assert np.allclose(o.x, t.x, rtol=0, atol=5.0 * elapsed + 1e-12)


def test_one_pass_matches_rebound_merging_overlap_rule():
    b = cluster_scene()
    ours, _, rounds = merge_contacts(b, "overlap")
    theirs, elapsed = _rebound_builtin_merge(b)
    assert len(ours) == len(theirs) == 4  # A, C+D, E+F and G
    _same_bodies(ours, theirs, elapsed)


@pytest.mark.parametrize("n", [100, 600])
def test_intact_hcp_sphere_one_body_as_in_rebound(n):
    from sph.synthetic import hcp_sphere

    x = hcp_sphere(n, 1.0)
    a = np.min(np.linalg.norm(x[1:] - x[0], axis=1))
    b = Bodies(x, np.zeros_like(x), np.ones(len(x)), np.full(len(x), 0.5525 * a))
    ours, _, _ = merge_contacts(b, "overlap")
    theirs, elapsed = _rebound_builtin_merge(b, steps=100)
    assert len(ours) == len(theirs) == 1
    _same_bodies(ours, theirs, elapsed)


def test_contacts_that_appear_after_merging_are_resolved():
    """B does not touch any particle of A, but the merged B touches the merged A: a second pass.
    (Pairwise merging in REBOUND can leave a corner particle of A behind here: which particles
    merge first moves the centre of mass, so sequential merging is order dependent.)"""
    b = cluster_scene(growth=True)
    first = contact_pairs(b, "overlap")
    assert not np.any(np.isin(first[0], np.arange(27)) & np.isin(first[1], np.arange(27, 35)))
    ours, label, rounds = merge_contacts(b, "overlap")
    assert rounds == 2 and len(ours) == 4
    assert np.all(label[:35] == label[0])


@pytest.mark.parametrize("rule, n_bodies", [("bound", 5), ("mutual", 6), ("approaching", 5)])
def test_one_pass_matches_rebound_with_the_other_rules(rule, n_bodies):
    """The bound, mutual and approaching rules through REBOUND's own collision search (our
    merging callback)."""
    from sph.reaccumulation.nbody import Reaccumulation, ReaccumulationSettings

    b = cluster_scene()
    ours, _, rounds = merge_contacts(b, rule)
    # E and F separate at 5 m/s, far above their mutual escape speed: they stay apart; C and D
    # approach at 0.3 m/s, also above it: they merge under "bound" and "approaching" only
    assert len(ours) == n_bodies
    s = ReaccumulationSettings(dt=1e-6, n_steps=60, G=1e-30, contact_rule=rule, cutoff_radius=1e3,
                               ballistic_factor=math.inf)
    res = Reaccumulation(b, s).run()
    theirs = res.bodies
    assert len(theirs) == n_bodies
    o, t = _sorted(ours), _sorted(theirs)
    assert np.allclose(o.m, t.m, rtol=1e-13)
    assert np.allclose(o.r, t.r, rtol=1e-13)
    assert np.allclose(o.v, t.v, rtol=1e-12, atol=1e-14)
    assert np.allclose(o.x, t.x, rtol=0, atol=5.0 * res.t_end + 1e-12)


def test_big_bodies_take_the_brute_force_path():
    """One body 50x larger than the rest is tested against everything (not via the cell list)."""
    rng = np.random.default_rng(7)
    x = rng.uniform(-100, 100, size=(300, 3))
    r = np.full(300, 1.0)
    x[0], r[0] = 0.0, 50.0
    b = Bodies(x, np.zeros_like(x), np.ones(300), r)
    ei, ej = contact_pairs(b, "overlap")
    d = np.linalg.norm(x[:, None] - x[None], axis=-1)
    expected = {(i, j) for i in range(300) for j in range(i + 1, 300) if d[i, j] < r[i] + r[j]}
    assert set(zip(ei.tolist(), ej.tolist())) == expected


@pytest.mark.parametrize("n", [2000, 60_000])
def test_synthetic_states_fill_the_parent_body(n):
    """The velocity-field model's particles carry the mass of a 10 km basalt sphere (their
    Eq. (12) spheres its volume), whatever the blocks' shifts, and no net momentum."""
    from sph.synthetic import synthetic_breakup

    st = synthetic_breakup(n, "supercatastrophic", seed=1)
    M = 2700.0 * 4 / 3 * np.pi * 5e3 ** 3
    assert st.m.sum() == pytest.approx(M, rel=0.03)
    assert np.sum(4 / 3 * np.pi * sphere_radius(st.m, st.rho) ** 3) == pytest.approx(M / 2700.0, rel=0.03)
    assert np.linalg.norm(st.momentum()) < 1e-10 * M


@pytest.mark.parametrize("rule", ["overlap", "mutual"])
def test_later_passes_that_test_only_merged_bodies_find_every_contact(rule):
    """merge_contacts re-tests only pairs with a merged body; a search over all pairs at every
    pass gives the same bodies."""
    from sph.handoff.contacts import _components, _merge_groups
    from sph.synthetic import synthetic_breakup

    st = synthetic_breakup(3000, "supercatastrophic", seed=4, impactor_particles=10)
    x, v, m = st.x, st.v - np.average(st.v, axis=0, weights=st.m), st.m
    b = Bodies(x, v, m, np.cbrt(3 * m / (4 * np.pi * st.rho)))
    ours, _, rounds = merge_contacts(b, rule)
    current, full_rounds = b, 0
    while True:
        ei, ej = contact_pairs(current, rule)
        if ei.size == 0:
            break
        lab, ng = _components(len(current), ei, ej)
        current = Bodies(*_merge_groups(lab, ng, current.x, current.v, current.m, current.r))
        full_rounds += 1
    assert rounds == full_rounds >= 2  # later passes were exercised
    o, t = _sorted(ours), _sorted(current)
    assert len(o) == len(t)
    assert np.allclose(o.m, t.m, rtol=1e-13) and np.allclose(o.x, t.x, rtol=1e-12, atol=1e-9)


def test_approaching_rule_lets_a_bound_receding_overlap_pass_until_it_turns_back():
    """pkdgrav-like rule: two overlapping spheres receding at 0.3 of their mutual escape speed
    are bound. "bound" and "mutual" merge them at the hand-off; "approaching" does not, and the
    N-body phase merges them only once gravity has turned them back (after their apex)."""
    from sph.reaccumulation.nbody import Reaccumulation, ReaccumulationSettings

    R, rho = 100.0, 2700.0
    m = 4.0 / 3.0 * math.pi * rho * R ** 3
    d = 1.9 * R
    u = 0.3 * math.sqrt(2.0 * G_SI * 2 * m / d)
    b = Bodies(np.array([[-0.5 * d, 0, 0], [0.5 * d, 0, 0]]), np.array([[-0.5 * u, 0, 0], [0.5 * u, 0, 0]]),
               np.array([m, m]), np.array([R, R]))
    assert contact_pairs(b, "bound")[0].size == 1 and contact_pairs(b, "mutual")[0].size == 1
    assert contact_pairs(b, "approaching")[0].size == 0
    assert contact_pairs(Bodies(b.x, -b.v, b.m, b.r), "approaching")[0].size == 1  # approaching: merges
    s = ReaccumulationSettings(dt=1.0, n_steps=20000, contact_rule="approaching", ballistic_factor=math.inf,
                               cutoff_radius=1e5)
    res = Reaccumulation(b, s).run()
    assert res.merges["t"].size == 1
    # radial two-body motion out to the apex s_max = d / (1 - 0.09) and back to contact at 2R
    from scipy.integrate import quad

    mu, s_max = G_SI * 2 * m, d / (1.0 - 0.09)
    t_of = lambda a: quad(lambda r: 1.0 / math.sqrt(2.0 * mu * (1.0 / r - 1.0 / s_max)), a, s_max)[0]
    t_contact = t_of(d) + t_of(2 * R)
    assert t_contact - 1e-6 <= res.merges["t"][0] <= t_contact + s.dt
