"""cell_list_pairs / neighbour_list against scipy cKDTree (brute-force reference)."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from nldem.neighbors import cell_list_pairs, neighbour_list


def reference_pairs(x, r, margin):
    if len(r) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    p = cKDTree(x).query_pairs(2 * r.max() + margin, output_type="ndarray").astype(np.int64)
    p = np.sort(p, axis=1)
    d = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=1)
    p = p[d <= r[p[:, 0]] + r[p[:, 1]] + margin]
    return p[np.lexsort((p[:, 1], p[:, 0]))]


@pytest.mark.parametrize("n,margin", [(0, 0.0), (1, 0.1), (2, 0.0), (500, 0.0), (3000, 0.002)])
def test_matches_ckdtree(n, margin):
    rng = np.random.default_rng(n)
    x = rng.random((n, 3)) * 0.1
    r = rng.uniform(0.002, 0.006, n)
    i, j = cell_list_pairs(x, r, margin)
    ref = reference_pairs(x, r, margin)
    assert i.dtype == np.int64 and j.dtype == np.int64
    assert np.array_equal(i, ref[:, 0]) and np.array_equal(j, ref[:, 1])
    assert np.all(i < j)


def test_sparse_and_anisotropic_box():
    rng = np.random.default_rng(3)
    x = rng.random((400, 3)) * np.array([100.0, 0.01, 0.01])  # long thin cloud: many empty cells
    x[:10] += 1e6  # far outliers
    r = np.full(400, 0.004)
    i, j = cell_list_pairs(x, r, 0.0)
    ref = reference_pairs(x, r, 0.0)
    assert np.array_equal(np.stack([i, j], 1), ref)


def test_full_csr_is_symmetric_and_sorted():
    rng = np.random.default_rng(5)
    x = rng.random((800, 3)) * 0.05
    r = rng.uniform(0.001, 0.003, 800)
    start, nbr = neighbour_list(x, r, 0.001)
    ref = reference_pairs(x, r, 0.001)
    assert start[-1] == 2 * len(ref)
    for a in range(0, 800, 37):
        seg = nbr[start[a]:start[a + 1]]
        assert np.all(np.diff(seg) > 0)
        expect = np.sort(np.concatenate([ref[ref[:, 0] == a, 1], ref[ref[:, 1] == a, 0]]))
        assert np.array_equal(seg, expect)


def test_deterministic():
    rng = np.random.default_rng(9)
    x = rng.random((2000, 3))
    r = rng.uniform(0.01, 0.03, 2000)
    a = cell_list_pairs(x, r, 0.01)
    b = cell_list_pairs(x.copy(), r.copy(), 0.01)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_bad_input():
    with pytest.raises(ValueError, match="x must have shape"):
        cell_list_pairs(np.zeros((3, 2)), np.ones(3), 0.0)
    with pytest.raises(ValueError, match="margin"):
        cell_list_pairs(np.zeros((3, 3)), np.ones(3), -1.0)


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 60), st.floats(0.0, 0.2), st.integers(0, 10_000))
def test_property_random(n, margin, seed):
    rng = np.random.default_rng(seed)
    x = rng.random((n, 3))
    r = rng.uniform(0.01, 0.15, n)
    i, j = cell_list_pairs(x, r, margin)
    ref = reference_pairs(x, r, margin)
    assert np.array_equal(np.stack([i, j], 1).reshape(-1, 2), ref)
