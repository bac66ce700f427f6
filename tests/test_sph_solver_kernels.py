import math

import numpy as np
import pytest
from scipy.integrate import quad

from sph.fragmentation.kernels import grad_factor, kernel, kernel_derivative


@pytest.mark.parametrize("h", [0.3, 1.0, 250.0])
def test_m4_kernel_is_normalised_and_compact(h):
    total = quad(lambda r: 4 * math.pi * r * r * kernel(r, h), 0, 2 * h, points=[h])[0]
    assert total == pytest.approx(1.0, rel=1e-10)
    assert kernel(2 * h, h) == 0.0 and kernel(3 * h, h) == 0.0
    assert kernel(0.0, h) == pytest.approx(1 / (math.pi * h ** 3))


def test_gradient_matches_finite_differences_and_is_finite_at_zero():
    h = 1.7
    for r in np.linspace(0.05, 3.3, 40):
        fd = (kernel(r + 1e-6, h) - kernel(r - 1e-6, h)) / 2e-6
        assert kernel_derivative(r, h) == pytest.approx(fd, rel=1e-6, abs=1e-12)
        assert grad_factor(r, h) * r == pytest.approx(kernel_derivative(r, h), rel=1e-12, abs=1e-300)
    assert grad_factor(0.0, h) == pytest.approx(-3 / (math.pi * h ** 5))
