import numpy as np
import pytest
from scipy.spatial.distance import cdist

from sph.fragmentation.neighbours import find_neighbours


def _brute(x, h):
    d = cdist(x, x)
    ok = d < (h[:, None] + h[None, :])
    np.fill_diagonal(ok, False)
    return [set(np.flatnonzero(row)) for row in ok]


@pytest.mark.parametrize("capacity", [96, 3])
def test_cell_list_matches_brute_force_for_strongly_varying_h(capacity):
    rng = np.random.default_rng(3)
    x = rng.normal(size=(700, 3)) * [1.0, 2.0, 0.5]
    # h spanning a factor ~30 so that many pairs are only found through the scatter extras
    h = 0.05 * np.exp(rng.uniform(0, np.log(30.0), size=700))
    # capacity 3 sends most rows through the overflow path and regrows the extras buffer
    offsets, index = find_neighbours(x, h, cell_factor=0.7, capacity=capacity, extra_capacity=1)
    expected = _brute(x, h)
    got = [set(index[offsets[i]:offsets[i + 1]].tolist()) for i in range(len(x))]
    assert got == expected
    # rows hold no duplicates and the relation is symmetric
    assert offsets[-1] == sum(len(s) for s in expected)
    assert sum(len(s) for s in expected) > 5 * len(x)


def test_single_particle_and_far_apart_particles_have_no_neighbours():
    x = np.array([[0.0, 0, 0], [10.0, 0, 0], [0, 1e6, 0]])
    offsets, index = find_neighbours(x, np.full(3, 1.0))
    assert offsets.tolist() == [0, 0, 0, 0] and index.size == 0
