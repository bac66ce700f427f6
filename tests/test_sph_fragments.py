"""The rheology that lets the SPH state reaccumulate into fragments (docs/fragments.md).

Unit tests of each option of the damaged-material rheology (damaged yield stress, sums only
over undamaged pairs of one body, the derivative criterion's small-value rule, the
corrected stress work) and of the randomly turned lattices, and a regression test against OpenSPH's reference states: our solver,
started from OpenSPH's state 0.62 s after contact, must reach its state 2 s later. The old
defaults fail it (slow mass 0.617 against 0.504, neighbour speed ratio 3.35 against 5.10).
"""
import math

import numpy as np
import pytest

from sph.fragmentation.config import FragmentationConfig, Numerics, Physics
from sph.fragmentation.equations import apply_yield
from sph.fragmentation.runner import _flaws_for
from sph.fragmentation.initial import lattice_body
from sph.fragmentation.integrator import Solver, _step_criteria
from sph.fragmentation.materials import basalt
from sph.fragmentation.rheology import yield_limited_stress
from sph.fragmentation.state import ParticleState

MAT = basalt()


def _traceless(rng, n, scale):
    a = rng.normal(scale=scale, size=(n, 3, 3))
    a = 0.5 * (a + a.transpose(0, 2, 1))
    a -= np.trace(a, axis1=1, axis2=2)[:, None, None] * np.eye(3) / 3.0
    return np.stack([a[:, 0, 0], a[:, 1, 1], a[:, 2, 2], a[:, 0, 1], a[:, 0, 2], a[:, 1, 2]], 1)


def _von_mises(S):
    ss = (S[:, :3] ** 2).sum(1) + 2.0 * (S[:, 3:] ** 2).sum(1)
    return np.sqrt(1.5 * ss)


def test_yield_limited_stress_keeps_s_and_removes_tension_only():
    s6 = (1e8, -4e7, -6e7, 2e7, -1e7, 3e7)
    sig = yield_limited_stress(-5e8, *s6, 0.75)
    np.testing.assert_allclose(sig[:3], np.array(s6[:3]) + 0.25 * 5e8, rtol=1e-14)
    assert sig[3:] == s6[3:]
    sig = yield_limited_stress(5e8, *s6, 1.0)     # compression survives full damage
    np.testing.assert_allclose(sig[:3], np.array(s6[:3]) - 5e8, rtol=1e-14)


@pytest.mark.parametrize("radial", [False, True])
def test_damaged_yield_returns_onto_the_reduced_surface(radial):
    rng = np.random.default_rng(3)
    n = 200
    S = _traceless(rng, n, 1e10)                       # far above any yield stress
    D = rng.uniform(0.0, 1.0, n)
    D[:10] = 1.0
    cbrt = np.cbrt(D)
    u = np.zeros(n)
    apply_yield(S, np.full(n, MAT.density), u, cbrt, MAT.as_array(), False, radial, True, 0)
    vm = _von_mises(S)
    Y = MAT.elasticity_limit * (1.0 - D)
    assert np.all(S[:10] == 0.0)                       # fully damaged: no deviatoric stress
    if radial:                                         # radial return lands on (1 - D) Y
        np.testing.assert_allclose(vm[10:], Y[10:], rtol=1e-12)
    else:                                              # the paper's f returns inside it
        assert np.all(vm[10:] <= Y[10:] * (1 + 1e-12))
    # without damaged_yield the undamaged Y0 is the limit, whatever D
    S2 = _traceless(rng, n, 1e10)
    apply_yield(S2, np.full(n, MAT.density), u, cbrt, MAT.as_array(), False, True, False, 0)
    np.testing.assert_allclose(_von_mises(S2), MAT.elasticity_limit, rtol=1e-12)


def test_drucker_prager_yield_of_the_solver_uses_the_state_pressure():
    """physics.yield_criterion = "drucker_prager": S returns onto sqrt(J2) = Y(P, D) with the
    Tillotson P of each particle, and a broken particle keeps shear strength (and stays in the
    strain-rate sums) only under compression."""
    from sph.fragmentation.equations import YIELD_DRUCKER_PRAGER, shear_active
    from sph.fragmentation.eos import tillotson
    from sph.fragmentation.rheology import drucker_prager_yield

    rng = np.random.default_rng(4)
    n = 400
    mat = MAT.as_array()
    rho = MAT.density * np.where(np.arange(n) % 2 == 0, 1.02, 0.99)   # compressed / in tension
    u = np.zeros(n)
    D = rng.uniform(0.0, 1.0, n)
    D[:40] = 1.0
    cbrt = np.cbrt(D)
    S = _traceless(rng, n, 1e10)
    apply_yield(S, rho, u, cbrt, mat, False, False, True, YIELD_DRUCKER_PRAGER)
    P = np.array([tillotson(r, 0.0, mat)[0] for r in rho])
    Y = np.array([drucker_prager_yield(P[i], D[i], MAT.cohesion, MAT.elasticity_limit,
                                       MAT.internal_friction, MAT.dry_friction) for i in range(n)])
    sqrt_j2 = np.sqrt(0.5 * ((S[:, :3] ** 2).sum(1) + 2.0 * (S[:, 3:] ** 2).sum(1)))
    np.testing.assert_allclose(sqrt_j2, Y, rtol=1e-12, atol=1e-6)
    broken_c, broken_t = (D == 1.0) & (P > 0), (D == 1.0) & (P < 0)
    assert broken_c.sum() == 20 and broken_t.sum() == 20
    np.testing.assert_allclose(sqrt_j2[broken_c], MAT.dry_friction * P[broken_c], rtol=1e-12)
    assert np.all(S[broken_t] == 0.0)
    active = np.empty(n, dtype=np.uint8)
    shear_active(cbrt, u, P, mat, False, YIELD_DRUCKER_PRAGER, active)
    assert np.all(active[broken_c] == 1) and np.all(active[broken_t] == 0)
    np.testing.assert_array_equal(active, (Y > 0).astype(np.uint8))
    assert np.all(active[(D < 1.0) & (P > 0)] == 1)            # compressed rock always holds
    shear_active(cbrt, u, P, mat, False, 0, active)            # von Mises: D = 1 is inactive
    assert np.all(active[D == 1.0] == 0)


def test_drucker_prager_needs_damaged_yield_and_is_a_named_choice():
    with pytest.raises(ValueError, match="physics.damaged_yield"):
        Physics(yield_criterion="drucker_prager", damaged_yield=False)
    with pytest.raises(ValueError, match="physics.yield_criterion"):
        Physics(yield_criterion="mohr_coulomb")
    with pytest.raises(ValueError, match="material.cohesion must be below material.elasticity_limit"):
        type(MAT)(**{**MAT.to_dict(), "cohesion": 4e9})


def _two_bodies(strength_on_impactor_only=True):
    """Two touching lattice balls at rho0, u = 0 (so P = 0), at rest, S only in body 1."""
    a = lattice_body(300, 1000.0, MAT.density, 1.2, body=0)
    b = lattice_body(300, 1000.0, MAT.density, 1.2, body=1, centre=(1000.0, 0.0, 0.0))
    st = ParticleState.concatenate([a, b])
    rng = np.random.default_rng(5)
    S = _traceless(rng, st.n, 1e7)
    if strength_on_impactor_only:
        S[st.body == 0] = 0.0
    st.S[:] = S
    return st


@pytest.mark.parametrize("restrict", [False, True])
def test_sum_only_undamaged_decouples_bodies_and_conserves(restrict):
    st = _two_bodies()
    s = Solver(st, MAT, Physics(fracture=False), Numerics(sum_only_undamaged=restrict))
    d = s.derivatives()
    m = st.m
    # momentum and energy rates sum to zero (round-off) with and without the pair mask
    dp = (m[:, None] * d["acc"]).sum(0)
    assert np.linalg.norm(dp) < 1e-12 * (m[:, None] * np.abs(d["acc"])).sum()
    dE = (m * (st.v * d["acc"]).sum(1) + m * d["du"]).sum()
    assert abs(dE) < 1e-12 * (m * np.abs(d["du"])).sum() + 1e-300
    # body 0 has no stress and no pressure: only body 1's shear stress can push it
    near = (st.body == 0) & (st.x[:, 0] > 350.0)
    push = np.abs(d["acc"][near]).max()
    if restrict:   # round-off of the traceless S only (its trace is ~1e-9 Pa)
        assert push < 1e-12
    else:
        assert push > 1e-6


def test_sum_only_undamaged_leaves_out_fully_damaged_particles():
    st = lattice_body(400, 1000.0, MAT.density, 1.2)
    rng = np.random.default_rng(7)
    st.S[:] = _traceless(rng, st.n, 1e7)
    st.v[:] = rng.normal(scale=1.0, size=(st.n, 3))
    dead = st.x[:, 0] > 0.0
    st.damage[dead] = 1.0
    phys = Physics(fracture=False, damaged_yield=True)
    s = Solver(st, MAT, phys, Numerics(sum_only_undamaged=True))
    d = s.derivatives()
    # a fully damaged particle has no coupled neighbour: no strain rate, no stress rate
    assert np.all(d["dS"][dead] == 0.0)
    assert np.any(d["dS"][~dead] != 0.0)


def test_skip_small_values_ignores_quantities_below_twice_their_floor():
    n = 2
    h = np.full(n, 100.0)
    csig = np.full(n, 1e3)
    zeros = np.zeros(n)
    S = np.zeros((n, 6))
    S[0, 0] = 1e6                       # far below 2 x the 1e7 Pa floor
    S[1, 0] = 1e9
    dS = np.zeros((n, 6))
    dS[:, 0] = 1e14                     # a huge stress rate in both
    floors = np.array([0.0, 0.0, 1e4, 1e7, 0.1])
    enabled = np.array([True, False, False, True, False])
    out = np.empty((5, n))
    _step_criteria(h, csig, zeros, zeros + 2700.0, zeros, S, zeros, zeros, zeros, dS, zeros,
                   1.0, 1.5, 3.0, 0.2, floors, enabled, False, out)
    assert np.all(np.isfinite(out[3]))
    _step_criteria(h, csig, zeros, zeros + 2700.0, zeros, S, zeros, zeros, zeros, dS, zeros,
                   1.0, 1.5, 3.0, 0.2, floors, enabled, True, out)
    assert out[3, 0] == np.inf and math.isfinite(out[3, 1])
    k = math.sqrt(1.5)                  # von Mises norms of the single xx components
    np.testing.assert_allclose(out[3, 1], 0.2 * (k * 1e9 + 1e7) / (k * 1e14), rtol=1e-12)


@pytest.mark.parametrize("corrected", [False, True])
def test_corrected_stress_work_breaks_energy_conservation(corrected):
    """OpenSPH's energy equation uses the corrected velocity gradient, the momentum equation the
    plain kernel gradient: energy is created where the correction tensor differs from 1 (the
    surface). With the plain gradient the SPH sums are an exact energy pair."""
    st = lattice_body(400, 1000.0, MAT.density, 1.2)
    rng = np.random.default_rng(11)
    st.S[:] = _traceless(rng, st.n, 1e7)
    st.v[:] = rng.normal(scale=1.0, size=(st.n, 3))
    s = Solver(st, MAT, Physics(fracture=False), Numerics(corrected_stress_work=corrected))
    d = s.derivatives()
    m = st.m
    dE = (m * (st.v * d["acc"]).sum(1) + m * d["du"]).sum()
    scale = (m * np.abs(d["du"])).sum()
    if corrected:
        assert abs(dE) > 1e-4 * scale
    else:
        assert abs(dE) < 1e-12 * scale


# ------------------------------------------------------------------ randomly turned lattices
def test_lattice_rotations_are_proper_seeded_and_keep_the_bodies_touching():
    from scipy.spatial import cKDTree

    from sph.fragmentation.config import Scene
    from sph.fragmentation.runner import prepare
    from sph.fragmentation.initial import impact_scene, lattice_rotations

    a, b = lattice_rotations(7)
    for r in (a, b):
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-12) and np.linalg.det(r) == pytest.approx(1.0)
    assert np.array_equal(lattice_rotations(7)[0], a) and not np.allclose(lattice_rotations(8)[0], a)
    args = (10e3, 1e3, 5e3, 45.0, 2000, None, 2700.0, 1.2)
    aligned = impact_scene(*args)
    turned = impact_scene(*args, rotations=(a, b))
    t0, t1 = aligned.body == 0, turned.body == 0
    assert np.allclose(turned.x[t1], aligned.x[t0] @ a.T)  # the target turned about its centre
    assert np.allclose(turned.v, aligned.v) and np.allclose(turned.m, aligned.m)
    # the turned impactor still touches the target: the closest pair is about one spacing apart
    spacing = float(np.cbrt(math.sqrt(2.0) * aligned.m[0] / 2700.0))
    gap = cKDTree(turned.x[t1]).query(turned.x[~t1])[0].min()
    assert 0.5 * spacing < gap < 1.3 * spacing
    # the scene option: "random" turns the lattices by the run's seed, "aligned" does not
    scene = dict(d_proj=1e3, n_target=2000)
    st_r = prepare(FragmentationConfig(scene=Scene(**scene), seed=3))[0]
    st_a = prepare(FragmentationConfig(scene=Scene(**scene, lattice="aligned"), seed=3))[0]
    assert np.array_equal(st_a.x, aligned.x) and not np.allclose(st_r.x, aligned.x)
    with pytest.raises(ValueError, match="scene.lattice"):
        Scene(**scene, lattice="cubic")


# ------------------------------------------------------------------ against OpenSPH
REF = "opensph_reference/opensph_1e4_d1km_5kms_45deg_t{}s.h5"


@pytest.mark.slow
def test_from_opensph_state_reaches_its_state_two_seconds_later(shared_data):
    """From OpenSPH's state at 0.62 s after contact to 2.62 s (N = 1e4): the default rheology
    gives the reference's slow mass (measured 0.518 vs 0.504; old defaults 0.617) and the
    neighbour speed ratio of its hand-off spheres (4.82 vs 5.10; old defaults 3.35)."""
    from sph.handoff.diagnostics import energy_partition, neighbour_binding
    from sph.fragmentation.snapshots import read_snapshot

    start = read_snapshot(shared_data(REF.format("1.0")), groups=False).state
    ref = read_snapshot(shared_data(REF.format("3.0")), groups=False).state
    cfg = FragmentationConfig()
    s = Solver(start, cfg.material, cfg.physics, cfg.numerics,
               flaws=_flaws_for(start, cfg, 1000.0))
    s.run(3.0)
    ours = s.state()
    e_ours, e_ref = energy_partition(ours, 5e3), energy_partition(ref, 5e3)
    assert abs(e_ours["slow_fraction"] - e_ref["slow_fraction"]) < 0.04
    b_ours, b_ref = neighbour_binding(ours), neighbour_binding(ref)
    assert abs(b_ours["ratio_median"] / b_ref["ratio_median"] - 1.0) < 0.15


def test_binding_ratio_of_a_smooth_expansion_is_its_strain_rate_over_the_gravity_rate():
    from sph.handoff.diagnostics import SEPARATION_BINS, binding_ratio

    rng = np.random.default_rng(2)
    x = rng.uniform(-4e3, 4e3, size=(20000, 3))
    e = 3e-3                                            # 1/s, homologous expansion v = e x
    v = e * x + np.array([7.0, -2.0, 1.0])              # plus a bulk motion, which must not count
    ratio = binding_ratio(x, v, rho=2700.0)
    k = math.sqrt(2.0 * math.pi * 6.674e-11 * 2700.0 / 3.0)
    for (lo, hi), z in zip(SEPARATION_BINS, ratio):
        median_r = ((lo ** 3 + hi ** 3) / 2.0) ** (1.0 / 3.0)   # pairs ~ r^2 dr inside a bin
        assert z == pytest.approx(e / k * median_r / math.sqrt(lo * hi), rel=0.03)
    # noise of 1 m/s per particle: the small separations are no longer bound, the large ones are
    noisy = binding_ratio(x, v + rng.normal(scale=1.0, size=v.shape))
    assert noisy[0] > 2.0 * ratio[0] and noisy[-1] < 1.3 * ratio[-1]
    assert np.isnan(binding_ratio(x[:20], v[:20])).all()          # too few pairs: NaN
