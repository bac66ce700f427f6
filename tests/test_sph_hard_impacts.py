"""Supercatastrophic and grazing impacts (issue 12, SPH item 3), at reduced resolution.

Supercatastrophic: d = 1.848 km at 7 km/s on D = 10 km (the paper's most energetic scene); the run
stays finite, its smoothing lengths bounded, its energy conserved, and the catalog reports no
largest remnant. Grazing: 75-85 deg, where most of the projectile misses. The geometric miss
(Eqs. 18-19) is compared with the run: the impactor mass the run decelerates lies between the
mass whose straight path crosses the target and the mass within the kernel's reach of it, and the
energy it loses exceeds Eq. (20)'s fraction at this resolution (docs/performance.md, "sph:
supercatastrophic and grazing impacts", has the figures at larger N).
"""
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import sph.handoff.spheres
from fits.energy import effective_area_fraction
from sph.fragmentation.config import FragmentationConfig, Scene
from sph.fragmentation.runner import FragmentationRun, prepare
from sph.pipeline import ImpactConfig, fast_reaccumulation, run_impact
from sph.fragmentation.state import IMPACTOR, TARGET

D_PB = 10e3


def grazing_figures(start, end, v_imp: float) -> dict:
    """The miss of a grazing impact, geometric and in the run (fractions of the impactor mass).

    ``area``: A / (pi r^2) of Eqs. (18)-(19) at the scene's impact parameter b = |y| of the
    impactor's centre (phi_b = arcsin(b / (R + r))); ``geometric``: impactor particles whose
    straight path (along -x) crosses the target sphere of radius R = D_pb / 2; ``reach``: those
    whose path comes within the kernel support h_t + h_p of the outermost target particle;
    ``decelerated``: those whose velocity changed by more than 0.1 v_imp between ``start`` and
    ``end``; ``ke_lost``: the fraction of the impactor's kinetic energy lost, the run's
    counterpart of Q_eff / Q.
    """
    imp = start.body == IMPACTOR
    tgt = start.body == TARGET
    m = start.m[imp]
    R = 0.5 * D_PB
    r = float(np.cbrt(6.0 * m.sum() / (math.pi * start.rho[imp][0]))) / 2.0
    centre = (m[:, None] * start.x[imp]).sum(0) / m.sum()
    b = float(math.hypot(centre[1], centre[2]))
    phi_b = math.degrees(math.asin(min(b / (R + r), 1.0)))
    path = np.hypot(start.x[imp, 1], start.x[imp, 2])
    edge = float(np.linalg.norm(start.x[tgt], axis=1).max())
    reach = edge + float(start.h[tgt].max() + start.h[imp].max())
    dv = np.linalg.norm(end.v[imp] - start.v[imp], axis=1) / v_imp
    ke0 = 0.5 * (m * (start.v[imp] ** 2).sum(1)).sum()
    ke1 = 0.5 * (end.m[imp] * (end.v[imp] ** 2).sum(1)).sum()
    return {"b": b, "phi_b": phi_b, "area": effective_area_fraction(D_PB, 2.0 * r, phi_b),
            "geometric": float(m[path < R].sum() / m.sum()), "reach": float(m[path < reach].sum() / m.sum()),
            "decelerated": float(m[dv > 0.1].sum() / m.sum()), "ke_lost": float(1.0 - ke1 / ke0)}


def run_checks(run: FragmentationRun) -> dict:
    """NaN, smoothing-length and energy figures of a finished run."""
    s = run.solver
    st = s.state()
    H = s.history
    E = H["kinetic_energy"] + H["internal_energy"]
    finite = all(np.all(np.isfinite(a)) for a in (st.x, st.v, st.rho, st.u, st.h, st.S, st.damage))
    return {"finite": finite, "energy_error": float(np.abs(E - E[0]).max() / abs(E[0])), "steps": s.step_count,
            "h_max": float(st.h.max())}


def test_default_placement_widens_the_impact_parameter_and_the_option_keeps_eq18():
    """placement="impact_parameter" puts the impactor's centre at b = (R + r) sin phi (the
    projected distance of Eqs. 18-19); the default line-of-centres placement adds about half a
    target lattice spacing times sin phi, which at 75 deg and N = 1000 turns a 3 % overlap into a
    geometric miss."""
    b_want = (0.5 * D_PB + 0.5 * 1848.0) * math.sin(math.radians(75.0))
    st, _, _ = prepare(FragmentationConfig(scene=Scene(d_proj=1848.0, phi=75.0, n_target=1000, n_impactor=1000,
                                                       placement="impact_parameter"), seed=1))
    f = grazing_figures(st, st, 5e3)
    assert f["b"] == pytest.approx(b_want, rel=1e-9)
    assert f["phi_b"] == pytest.approx(75.0, abs=1e-6)
    assert 0.01 < f["geometric"] < f["area"]     # a sliver of a sphere holds less mass than its area
    # the particles touch at t = 0: the closest pair is about the mean lattice spacing apart
    imp = st.body == IMPACTOR
    gap = np.min(np.linalg.norm(st.x[imp][:, None, :] - st.x[~imp][None, :, :], axis=2))
    assert 0.3 * st.h[~imp].max() < gap < st.h[~imp].max()
    st, _, _ = prepare(FragmentationConfig(scene=Scene(d_proj=1848.0, phi=75.0, n_target=1000, n_impactor=1000),
                                           seed=1))
    f = grazing_figures(st, st, 5e3)
    assert f["b"] > b_want + 300.0 and f["phi_b"] > 85.0 and f["geometric"] == 0.0
    with pytest.raises(ValueError, match="scene.placement must be one of line_of_centres, impact_parameter; got 'x'"):
        Scene(d_proj=1e3, placement="x")


@pytest.mark.parametrize("phi", [75.0, 85.0])
def test_grazing_impact_is_stable_and_its_miss_matches_the_geometry_within_the_kernel(phi):
    """d = 1.848 km at 5 km/s, 1000 + 100 particles to 0.6 s: finite, energy and h bounded; the
    decelerated impactor mass lies between the geometric and the kernel-reach fractions."""
    cfg = FragmentationConfig(scene=Scene(d_proj=1848.0, v_imp=5e3, phi=phi, n_target=1000,
                                          placement="impact_parameter"), t_handoff=0.6, seed=1)
    run = FragmentationRun(cfg)
    start = run.solver.state()
    end = run.run(progress=False)
    c = run_checks(run)
    assert c["finite"] and c["energy_error"] < 1e-5           # measured 2e-7 - 6e-7
    assert c["h_max"] < 1.2 * start.h.max()                   # no runaway smoothing length
    f = grazing_figures(start, end, 5e3)
    assert f["phi_b"] == pytest.approx(phi, abs=1e-6)
    # the run decelerates what the kernel reaches, at least what the geometry says
    assert f["geometric"] <= f["decelerated"] <= f["reach"]
    assert f["decelerated"] < 0.9                            # most of the projectile flies past
    # Eq. (20) assumes the overlap delivers all its energy; here the kernel's reach
    # (h ~ 1 km against an overlap depth of 200 m at 75 deg, 23 m at 85 deg) couples more
    assert f["area"] < f["ke_lost"] < 0.3


def test_supercatastrophic_impact_leaves_no_largest_remnant(tmp_path):
    """d = 1.848 km at 7 km/s (Q/Q*_D = 20 with Benz & Asphaug's basalt law): finite, bounded h,
    energy conserved, and the whole pipeline (fast N-body preset) reports no largest remnant."""
    frag = FragmentationConfig(scene=Scene(d_proj=1848.0, v_imp=7e3, phi=45.0, n_target=500), t_handoff=2.0,
                               seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sph.handoff.spheres.HandoffWarning)  # 2 s is early: the test runs fast
        run = run_impact(ImpactConfig(fragmentation=frag, reaccumulation=fast_reaccumulation()), tmp_path,
                         progress=False, log=lambda m: None)
    from sph.fragmentation.snapshots import read_snapshot

    snap = read_snapshot(tmp_path / "impact.h5")
    st = snap.state
    H = snap.diagnostics
    E = np.asarray(H["kinetic_energy"]) + np.asarray(H["internal_energy"])
    assert all(np.all(np.isfinite(a)) for a in (st.x, st.v, st.u, st.h, st.damage))
    assert np.abs(E - E[0]).max() < 1e-4 * E[0]               # measured 1e-5 at N = 1000, 2 s
    st0, _, _ = prepare(frag)
    assert st.h.max() < 1.5 * st0.h.max()
    assert (st.damage[st.body == TARGET] > 0.99).mean() > 0.8
    cat = run.catalog
    assert not cat.largest_remnant_exists
    assert math.isnan(cat.largest_remnant_fraction)
    assert cat.mass[0] < 0.05 * cat.total_mass and cat.n_fragments > 0.5 * st.n
    assert cat.largest_fragment_fraction == pytest.approx(cat.mass[0] / cat.total_mass)
    assert cat.mass.sum() + cat.vapour_mass == pytest.approx(st.m.sum(), rel=1e-12)


def grazing_catalog(phi: float, n_target: int, directory) -> dict:
    """A grazing impact (d = 1.848 km at 5 km/s, placement "impact_parameter", t_handoff 2 s) through
    the whole pipeline (fast N-body preset): M_lr/M_tot, M_lf/M_tot, the fraction of the
    impactor's mass in the largest remnant, Q_eff/Q*_D (Eqs. 18-20, Benz & Asphaug's basalt law)
    and Eq. (23)'s M_lr/M_tot there."""
    from fits.energy import effective_impact_energy, impact_energy, qd_star
    from fits.relations import get
    from sph.fragmentation.snapshots import read_snapshot

    frag = FragmentationConfig(scene=Scene(d_proj=1848.0, v_imp=5e3, phi=phi, n_target=n_target,
                                           placement="impact_parameter"), t_handoff=2.0, seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sph.handoff.spheres.HandoffWarning)
        run = run_impact(ImpactConfig(fragmentation=frag, reaccumulation=fast_reaccumulation()), directory,
                         progress=False, log=lambda m: None)
    cat = run.catalog
    x = effective_impact_energy(D_PB, 1848.0, 5e3, phi) / qd_star(D_PB)
    ke_lost = grazing_figures(prepare(frag)[0], read_snapshot(Path(directory) / "impact.h5").state, 5e3)["ke_lost"]
    x_run = impact_energy(D_PB, 1848.0, 5e3) / qd_star(D_PB) * ke_lost
    relation = get("sevecek2017")
    return {"lr_exists": cat.largest_remnant_exists, "m_lr": cat.largest_remnant_fraction,
            "m_lf": cat.largest_fragment_fraction, "impactor_in_lr": float(cat.mass_impactor[0] / cat.impactor_mass),
            "q_eff_ratio": float(x), "eq23": float(relation.largest_remnant(x, 5e3)),
            "q_run_ratio": float(x_run), "eq23_run": float(relation.largest_remnant(x_run, 5e3)),
            "n_fragments": cat.n_fragments}


def test_grazing_catalog_keeps_a_remnant_without_the_projectile_and_follows_the_coupling(tmp_path):
    """At 75 and 85 deg (N = 1000): a largest remnant exists and holds none of the projectile
    (it flew past); the remnant is larger the closer to grazing, and lies between Eq. (23) at the
    run's own coupling (Q/Q*_D times the impactor's kinetic energy lost; part of that heats the
    impactor) and Eq. (23) at Q_eff/Q*_D, which the run exceeds: measured M_lr 0.54 and 0.82
    between 0.51 and 0.65, 0.66 and 0.98."""
    c75 = grazing_catalog(75.0, 1000, tmp_path / "75")
    c85 = grazing_catalog(85.0, 1000, tmp_path / "85")
    for c in (c75, c85):
        assert c["lr_exists"] and c["impactor_in_lr"] < 0.05
        assert c["eq23_run"] - 0.02 < c["m_lr"] < c["eq23"] + 0.02
        assert c["m_lf"] < 0.1 * c["m_lr"]
    assert c75["q_eff_ratio"] > 10 * c85["q_eff_ratio"]
    assert c85["m_lr"] > c75["m_lr"] + 0.1
