"""Invariance of the solid-body equations: translation, rest, rigid rotation."""
import numpy as np

from sph.fragmentation.config import Numerics, Physics
from sph.fragmentation.initial import lattice_body
from sph.fragmentation.integrator import Solver
from sph.fragmentation.materials import basalt

MAT = basalt()
RHO0 = MAT.density
NO_DAMAGE = Physics(fracture=False)


def _ball(n=800, diameter=1000.0):
    return lattice_body(n, diameter, RHO0, 1.2)


def test_uniform_translation_has_zero_strain_rate_and_stays_undeformed():
    b = _ball()
    b.v[:] = [1200.0, -300.0, 50.0]
    s = Solver(b, MAT, NO_DAMAGE, Numerics())
    d = s.derivatives()
    # v_j - v_i = 0 exactly for every pair: no strain rate, no stress rate, no compression
    assert np.all(d["dS"] == 0.0) and np.all(d["drho"] == 0.0) and np.all(d["du"] == 0.0)
    s.run(0.05)
    st = s.state()
    assert s.step_count > 5
    np.testing.assert_allclose(st.x - b.x, b.v * st.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(st.v, b.v, rtol=0, atol=1e-12)
    assert np.all(st.S == 0.0) and np.all(st.rho == RHO0) and np.all(st.p == 0.0)


def test_body_at_rest_stays_at_rest():
    b = _ball()
    s = Solver(b, MAT, NO_DAMAGE, Numerics())
    d = s.derivatives()
    st = s.state()
    # continuity density starts at rho0 everywhere (also in the outer shell): P(rho0, 0) = 0
    assert np.all(st.p == 0.0)
    assert np.all(d["acc"] == 0.0)
    s.run(0.05)
    st = s.state()
    assert np.all(st.v == 0.0) and np.all(st.x == b.x) and np.all(st.rho == RHO0)


class RigidRotation:
    """Holds a body in rigid rotation about z (an external centripetal acceleration
    replacing the SPH forces), so the stress equation sees an exactly rigid motion."""

    def __init__(self, omega):
        self.omega = omega

    def add_acceleration(self, x, m, h, acc):
        acc[:, 0] = -self.omega ** 2 * x[:, 0]
        acc[:, 1] = -self.omega ** 2 * x[:, 1]
        acc[:, 2] = 0.0

    def potential_energy(self, x, m, h):
        return 0.5 * self.omega ** 2 * float(np.sum(m * (x[:, 0] ** 2 + x[:, 1] ** 2)))


def _spinning_solver(omega, S0=None, rotation_terms=True, correction=True):
    b = _ball()
    b.v[:, 0] = -omega * b.x[:, 1]
    b.v[:, 1] = omega * b.x[:, 0]
    if S0 is not None:
        b.S[:] = S0
    # a small Courant number keeps the integrated orbit rigid to ~1e-8 in radius
    num = Numerics(rotation_terms=rotation_terms, strain_rate_correction=correction,
                   criteria=("courant",), courant=0.2)
    return b, Solver(b, MAT, NO_DAMAGE, num, accelerations=[RigidRotation(omega)])


def _body_frame(S6, angle):
    """Rotate stored stresses back by -angle about z: R^T S R."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T = np.empty((S6.shape[0], 3, 3))
    T[:, 0, 0], T[:, 1, 1], T[:, 2, 2] = S6[:, 0], S6[:, 1], S6[:, 2]
    T[:, 0, 1] = T[:, 1, 0] = S6[:, 3]
    T[:, 0, 2] = T[:, 2, 0] = S6[:, 4]
    T[:, 1, 2] = T[:, 2, 1] = S6[:, 5]
    return np.einsum("ji,njk,kl->nil", R, T, R)


def test_rigid_rotation_of_unstressed_body_produces_no_deviatoric_stress():
    omega = 2.0
    _, s = _spinning_solver(omega)
    d = s.derivatives()
    scale = 2 * MAT.shear_modulus * omega
    # with the kernel-moment correction the strain rate of a rigid rotation vanishes at
    # every particle, including the free surface (rotation terms on, S = 0)
    assert np.abs(d["dS"]).max() < 1e-9 * scale
    assert np.abs(d["drho"]).max() < 1e-9 * RHO0 * omega
    # without the correction the surface particles see a spurious strain rate
    _, s_uncorr = _spinning_solver(omega, correction=False)
    assert np.abs(s_uncorr.derivatives()["dS"]).max() > 1e-3 * scale


def test_rotation_terms_carry_a_stress_with_the_rotating_body():
    """The 'show why' test of the Jaumann terms (absent from the paper's Eq. 4).

    A body carrying a uniform deviatoric stress S0 turns rigidly by 0.3 rad. With the
    rotation terms the stress turns with the material (its body-frame value stays S0);
    without them it stays fixed in space, i.e. in the material a spurious deviatoric
    stress of order 2 * 0.3 * |S0| appears although the body never deformed.
    """
    omega, turn = 2.0, 0.3
    S0 = np.array([2e7, -1e7, -1e7, 5e6, 0.0, 0.0])
    S0_t = _body_frame(S0[None, :], 0.0)[0]
    errors = {}
    for on in (True, False):
        _, s = _spinning_solver(omega, S0, rotation_terms=on)
        s.run(turn / omega)
        S_body = _body_frame(s.state().S, s.t * omega)
        errors[on] = np.abs(S_body - S0_t).max() / np.abs(S0).max()
    assert errors[True] < 1e-3
    assert errors[False] > 0.3
