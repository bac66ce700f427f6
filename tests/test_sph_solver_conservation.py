"""Conservation in a collision of two small basalt spheres (strength and fracture on)."""
import numpy as np
import pytest

from sph.fragmentation.config import FragmentationConfig, Numerics, Scene
from sph.fragmentation.runner import prepare
from sph.fragmentation.integrator import Solver


def _collide(numerics, t_end=0.5):
    cfg = FragmentationConfig(
        scene=Scene(D_pb=1000.0, d_proj=500.0, v_imp=1000.0, phi=30.0, n_target=500,
                    n_impactor=150),
        numerics=numerics)
    state, flaws, _ = prepare(cfg)
    s = Solver(state, cfg.material, cfg.physics, cfg.numerics, flaws=flaws)
    s.run(t_end)
    return s


@pytest.fixture(scope="module")
def default_run():
    return _collide(Numerics())


def test_linear_momentum_is_conserved_to_round_off(default_run):
    H = default_run.history
    p = np.asarray(H["momentum"])
    p0 = np.linalg.norm(p[0])
    assert default_run.step_count > 100
    # pair forces are antisymmetric (symmetrised h): only round-off remains
    assert np.abs(p - p[0]).max() < 1e-13 * p0
    # the masses never change; their sum, taken in the solver's spatial order, moves only by the
    # round-off of summing N terms in another order (measured 6.4e-15 at N = 1925; bound N eps)
    n = default_run.state().m.size
    np.testing.assert_allclose(H["mass"], H["mass"][0], rtol=n * np.finfo(float).eps)


def test_energy_error_is_small_and_shrinks_with_the_step(default_run):
    """|dE|/E0 < 1e-5 at the default step criteria (C = 1, k = 0.2; measured 1.3e-6, and 2e-3
    before the damage corrector was made irreversible); quartering both step factors reduces it
    by more than 2x (measured 2.8x; halving them only 1.1x: a floor from the clipped fields)."""
    H = default_run.history
    E = H["kinetic_energy"] + H["internal_energy"]
    err = np.abs(E - E[0]).max() / E[0]
    # a real collision: most of the kinetic energy is dissipated and the bodies are damaged
    assert H["internal_energy"][-1] > 0.3 * E[0]
    assert default_run.state().damage.max() > 0.5
    assert err < 1e-5
    fine = _collide(Numerics(courant=0.25, derivative_factor=0.05))
    Hf = fine.history
    Ef = Hf["kinetic_energy"] + Hf["internal_energy"]
    assert np.abs(Ef - Ef[0]).max() / Ef[0] < err / 2.0


def test_small_runs_step_on_one_thread_with_the_same_result(monkeypatch):
    """Below SERIAL_BELOW particles a step runs on one numba thread (sph.fragmentation.integrator) and gives the
    state the threaded kernels give; the caller's thread count is restored after each step."""
    import numba

    import sph.fragmentation.integrator as integrator

    def run(serial_below):
        monkeypatch.setattr(integrator, "SERIAL_BELOW", serial_below)
        cfg = FragmentationConfig(scene=Scene(D_pb=1000.0, d_proj=500.0, v_imp=1000.0, phi=30.0,
                                              n_target=500, n_impactor=150))
        state, flaws, _ = prepare(cfg)
        s = Solver(state, cfg.material, cfg.physics, cfg.numerics, flaws=flaws)
        seen = []
        for _ in range(30):
            s.step()
            seen.append(numba.get_num_threads())
        return s.state(), seen

    threads = numba.get_num_threads()
    one, seen = run(10_000)
    assert seen == [threads] * 30
    both, _ = run(0)
    for name in ("x", "v", "rho", "u", "h", "S", "damage"):
        np.testing.assert_allclose(getattr(one, name), getattr(both, name), rtol=1e-12, atol=1e-300,
                                   err_msg=name)
