"""Acoustic waves trapped in an undamaged cavity (issue 12, SPH item 2; the paper's Appendix C):
the Nakamura & Fujiwara (1991) experiment, a 6 cm basalt target hit at 3.2 km/s and 30 deg by a
0.7 cm nylon sphere (1.15 g/cm^3), at reduced resolution. The solver has one material for all
particles (``FragmentationConfig.material``), so the projectile is a basalt sphere of the nylon
sphere's mass (d = 0.7 cm (1.15 / 2.7)^(1/3) = 0.527 cm): the same momentum and energy, a denser,
stiffer impactor. Per-body materials would have to reach every numba kernel (EOS, yielding,
damage, the pair loop), which is not a small change.

Measured: whether the pressure of the undamaged target relaxes, the energy error, and what the
damage cap (``numerics.damage_limit``, the paper's 1 - D = 1e-12) and a stronger artificial
viscosity or Price's conductivity change. Figures at larger N and to 200 us:
docs/performance.md, "sph: acoustic waves in an undamaged cavity".
"""
import dataclasses

import numpy as np
import pytest

from sph.fragmentation.config import FragmentationConfig, Numerics, Scene
from sph.fragmentation.runner import prepare
from sph.fragmentation.integrator import Solver
from sph.fragmentation.state import IMPACTOR, TARGET

D_TARGET = 0.06                                   # m
D_NYLON, RHO_NYLON = 7e-3, 1150.0                 # m, kg/m^3
D_EQUAL_MASS = D_NYLON * (RHO_NYLON / 2700.0) ** (1.0 / 3.0)


def cavity(numerics: Numerics, n_target: int = 500, times=(25e-6, 50e-6, 100e-6)):
    """The Appendix C scene; returns (solver, rows), one row per time of ``times`` [s]: t, the
    relative energy error, the undamaged (D < 0.5) fraction of the target, the rms pressure of
    its undamaged particles [Pa], the target's mean damage. ``numerics`` gets dt_min = 1e-13 s and
    dt_max = 1e-6 s (the defaults are for km-sized bodies)."""
    numerics = dataclasses.replace(numerics, dt_min=1e-13, dt_max=1e-6)
    cfg = FragmentationConfig(scene=Scene(D_pb=D_TARGET, d_proj=D_EQUAL_MASS, v_imp=3.2e3, phi=30.0,
                                          n_target=n_target, n_impactor=100), numerics=numerics, seed=1)
    state, flaws, _ = prepare(cfg)
    s = Solver(state, cfg.material, cfg.physics, cfg.numerics, flaws=flaws)
    rows = []
    for t in times:
        s.run(t)
        st = s.state()
        tgt = st.body == TARGET
        und = tgt & (st.damage < 0.5)
        p_rms = float(np.sqrt(np.mean(st.p[und] ** 2))) if und.any() else 0.0
        rows.append({"t": t, "energy_error": (s.total_energy() - s.energy0) / s.energy0,
                     "undamaged": float(und.sum() / tgt.sum()), "p_rms": p_rms,
                     "damage": float(st.damage[tgt].mean())})
    return s, rows


TIMES = (5e-6, 25e-6, 50e-6, 100e-6, 200e-6)


def test_the_equal_mass_projectile_carries_the_nylon_spheres_momentum():
    state, _, _ = prepare(FragmentationConfig(scene=Scene(D_pb=D_TARGET, d_proj=D_EQUAL_MASS, v_imp=3.2e3,
                                                          phi=30.0, n_target=500, n_impactor=100)))
    m_nylon = RHO_NYLON * np.pi / 6.0 * D_NYLON ** 3
    imp = state.body == IMPACTOR
    assert state.m[imp].sum() == pytest.approx(m_nylon, rel=1e-12)
    assert np.abs(state.m[imp] * state.v[imp, 0]).sum() == pytest.approx(m_nylon * 3.2e3, rel=1e-12)
    assert D_EQUAL_MASS == pytest.approx(5.27e-3, rel=1e-3)


@pytest.fixture(scope="module")
def runs():
    return {name: cavity(num, 500, TIMES)[1] for name, num in
            (("default", Numerics()), ("cap", Numerics(damage_limit=1e-12)))}


def test_pressure_in_the_undamaged_cavity_relaxes_and_energy_is_conserved(runs):
    """Default numerics, 500 target particles to 200 us (15 sound crossings): the rms pressure of
    the undamaged particles falls from ~50 MPa at 5 us to a few MPa (measured 49 -> 3 MPa), the
    energy error stays < 1e-4 (measured 2.5e-5, constant after the impact), and an undamaged core
    survives (measured 13 % of the particles)."""
    rows = runs["default"]
    assert all(abs(r["energy_error"]) < 1e-4 for r in rows)
    assert rows[-1]["p_rms"] < 0.1 * rows[0]["p_rms"]
    assert rows[0]["p_rms"] > 2e7
    assert abs(rows[-1]["energy_error"] - rows[1]["energy_error"]) < 1e-6
    assert 0.05 < rows[-1]["undamaged"] < 0.5


def test_the_damage_cap_freezes_the_undamaged_region(runs):
    """With 1 - D >= 1e-12 the undamaged fraction does not change after 50 us (measured 0.08 from
    50 to 200 us), the energy error stays < 1e-4 (2.8e-5); the default keeps eroding the cavity's
    boundary slowly (0.19 -> 0.13 at this resolution)."""
    cap = runs["cap"]
    assert all(abs(r["energy_error"]) < 1e-4 for r in cap)
    assert abs(cap[-1]["undamaged"] - cap[2]["undamaged"]) <= 0.01
    assert cap[-1]["p_rms"] < 0.1 * cap[0]["p_rms"]
    d = runs["default"]
    assert d[2]["undamaged"] - d[-1]["undamaged"] > abs(cap[2]["undamaged"] - cap[-1]["undamaged"])
