"""Morton order of the particles (nldem.bonds.ordering)."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from nldem.bonds.ordering import _spread, morton_codes, spatial_order


def _interleave(a, b, c):
    code = 0
    for bit in range(21):
        code |= ((a >> bit) & 1) << (3 * bit + 2)
        code |= ((b >> bit) & 1) << (3 * bit + 1)
        code |= ((c >> bit) & 1) << (3 * bit)
    return code


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**21 - 1), st.integers(0, 2**21 - 1), st.integers(0, 2**21 - 1))
def test_codes_interleave_the_bits_of_the_three_axes(a, b, c):
    got = (int(_spread(np.uint64(a))) << 2) | (int(_spread(np.uint64(b))) << 1) | int(_spread(np.uint64(c)))
    assert got == _interleave(a, b, c)


def test_unit_cube_corners_follow_the_z_curve():
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    rng = np.random.default_rng(0)
    perm = rng.permutation(8)
    order = spatial_order(corners[perm])
    # x is the most significant axis, then y, then z: the sorted corners are in binary order
    np.testing.assert_array_equal(corners[perm][order], corners)
    assert np.all(np.diff(morton_codes(corners).astype(np.float64)) > 0)


def test_the_order_is_a_permutation_that_shortens_index_jumps_of_neighbours():
    rng = np.random.default_rng(1)
    x = rng.uniform(size=(5000, 3))
    order = spatial_order(x)
    assert sorted(order.tolist()) == list(range(5000))
    step = np.linalg.norm(np.diff(x[order], axis=0), axis=1).mean()
    assert step < 0.25 * np.linalg.norm(np.diff(x, axis=0), axis=1).mean()
