import numpy as np
import pytest

from sph.fragmentation.state import IMPACTOR, ParticleState


def _two():
    s = ParticleState.empty(2)
    s.x[:] = [[1.0, 0, 0], [-1.0, 0, 0]]
    s.v[:] = [[0, 1.0, 0], [0, -1.0, 0]]
    s.m[:] = 2.0
    s.u[:] = 3.0
    s.body[1] = IMPACTOR
    return s


def test_conserved_quantities_of_two_particles():
    s = _two()
    assert s.total_mass() == 4.0
    np.testing.assert_allclose(s.momentum(), 0.0)
    # L = sum m r x v = 2 * (1 * 1) * 2 along z
    np.testing.assert_allclose(s.angular_momentum(), [0, 0, 4.0])
    assert s.kinetic_energy() == pytest.approx(2.0)
    assert s.total_energy() == pytest.approx(2.0 + 12.0)


def test_shapes_are_checked_and_dtypes_converted():
    s = _two()
    assert s.body.dtype == np.int32 and s.S.shape == (2, 6)
    arrays = s.arrays()
    arrays["S"] = np.zeros((2, 3))
    with pytest.raises(ValueError, match="S must have shape"):
        ParticleState(**arrays)


def test_take_and_concatenate_round_trip():
    s = _two()
    both = ParticleState.concatenate([s, s.take([1])])
    assert both.n == 3 and list(both.body) == [0, 1, 1]
    c = both.copy()
    c.x[0, 0] = 99.0
    assert both.x[0, 0] == 1.0
