"""The compiled row checks of nldem.monitor agree with the array forms they replace."""
import numpy as np
import pytest

from nldem.monitor import _min_ratio, _scan_particles


def _array_scan(x, v, lo, hi, ejected):
    bad = ~np.isfinite(x).all(axis=1) | ~np.isfinite(v).all(axis=1)
    k = int(np.flatnonzero(bad)[0]) if bad.any() else -1
    out = ((x < lo) | (x > hi)).any(axis=1) & ~ejected
    return k, bool(out.any())


@pytest.mark.parametrize("seed", range(6))
def test_particle_scan_matches_the_array_check(seed):
    rng = np.random.default_rng(seed)
    n = 500
    x = rng.standard_normal((n, 3))
    v = rng.standard_normal((n, 3))
    lo, hi = np.full(3, -3.0), np.full(3, 3.0)
    ejected = rng.random(n) < 0.05
    if seed % 2:
        x[rng.integers(n), rng.integers(3)] = [np.nan, np.inf, -np.inf][seed % 3]
    if seed % 3 == 0:
        v[rng.integers(n), rng.integers(3)] = np.nan
    if seed >= 4:  # out only where ejected: not counted
        x[ejected, 0] = 10.0
    assert _scan_particles(x, v, lo, hi, ejected) == _array_scan(x, v, lo, hi, ejected)
    x2 = x.copy()
    x2[~np.isfinite(x2)] = 0.0
    v2 = np.nan_to_num(v)
    x2[7, 2] = -4.0  # one new particle out of the box
    ejected[7] = False
    assert _scan_particles(x2, v2, lo, hi, ejected) == _array_scan(x2, v2, lo, hi, ejected) == (-1, True)


def test_min_ratio_is_argmin_of_the_ratio():
    rng = np.random.default_rng(3)
    a, b = rng.random(1000) + 0.1, rng.random(1000) + 0.1
    k, m = _min_ratio(a, b)
    q = a / b
    assert k == int(np.argmin(q)) and m == q[k]
    a[[5, 9]] = a[int(np.argmin(q))] * 0.0  # two equal smallest: the first
    k, m = _min_ratio(a, b)
    assert (k, m) == (5, 0.0)
    a[600] = np.nan  # argmin returns the first NaN
    k, m = _min_ratio(a, b)
    assert k == int(np.argmin(a / b)) == 600 and np.isnan(m)
