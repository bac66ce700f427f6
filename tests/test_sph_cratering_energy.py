"""Energy conservation in a small, slow cratering impact (issue 12, SPH item 1; the paper's
Appendix B): D = 1 km target, d = 22 m projectile of 100 particles lighter than the target's
(the paper's resolution of small projectiles), 3 km/s, 45 deg. The paper's total energy grows
under its predictor-corrector (Figs. B.7-B.8). The solver has one integrator (the
predictor-corrector of sph.fragmentation.integrator); tighter step criteria at two levels stand in for the
more accurate alternative (the paper's Bulirsch-Stoer), which it does not have.
Figures at larger N: docs/performance.md, "sph: small, slow cratering".
"""
import numpy as np
import pytest

from sph.fragmentation.config import FragmentationConfig, Numerics, Scene
from sph.fragmentation.runner import prepare
from sph.fragmentation.integrator import Solver

#: The default integrator's bound on |E(t) - E0| / E0 over the reduced run (E0: the impact energy).
DEFAULT_BOUND = 1e-4


def cratering(numerics: Numerics, n_target: int = 1000, t_end: float = 0.3):
    """The Appendix B scene run to ``t_end`` [s]; returns (solver, t, (E(t) - E0) / E0)."""
    cfg = FragmentationConfig(scene=Scene(D_pb=1e3, d_proj=22.0, v_imp=3e3, phi=45.0, n_target=n_target,
                                          n_impactor=100), numerics=numerics, seed=1)
    state, flaws, _ = prepare(cfg)
    s = Solver(state, cfg.material, cfg.physics, cfg.numerics, flaws=flaws)
    s.run(t_end)
    H = s.history
    E = H["kinetic_energy"] + H["internal_energy"]
    return s, H["t"], (E - E[0]) / E[0]


@pytest.fixture(scope="module")
def default_run():
    return cratering(Numerics())


def test_default_integrator_holds_its_bound_and_the_energy_does_not_grow(default_run):
    """|dE|/E0 < DEFAULT_BOUND (measured 4.0e-5 at N = 1000 to 0.3 s); after the contact phase
    (t > 0.1 s) the error stays put, no secular growth as in the paper's Fig. B.7 (measured
    change 1e-7)."""
    s, t, e = default_run
    st = s.state()
    tgt = st.body == 0
    # a real crater: the projectile's energy went into the target, which is damaged near the impact
    assert (st.m[tgt] * st.u[tgt]).sum() > 0.3 * s.energy0
    assert 0.0 < (st.m[tgt] * st.damage[tgt]).sum() / st.m[tgt].sum() < 0.5
    assert s.step_count > 300
    assert np.abs(e).max() < DEFAULT_BOUND
    late = t > 0.1
    assert np.ptp(e[late]) < 1e-6


def test_tighter_criteria_shrink_the_error_as_dt_squared(default_run):
    """Halving the Courant number and the derivative factor (C = 0.5, k = 0.1) divides the largest
    error by about 4, the predictor-corrector's second order (measured 4.5)."""
    _, _, e = default_run
    _, _, e_half = cratering(Numerics(courant=0.5, derivative_factor=0.1))
    ratio = np.abs(e).max() / np.abs(e_half).max()
    assert 3.0 < ratio < 6.0
