"""Eigenvalue-free bounds on the principal stresses (scalar, numba-jitted), for surface bounds.

With q = I1/3 and p = sqrt(J2/3), the principal stresses are q + 2p cos(theta - 2 pi k/3), so
s1 <= q + 2p and s3 >= q - 2p; Gershgorin discs give s1 <= max_i(a_ii + sum_j |a_ij|) and
s3 >= min_i(a_ii - sum_j |a_ij|). Both are then tightened by a few guarded Newton steps on the
characteristic polynomial from outside the spectrum (:func:`refine_s1_s3`), which stay bounds.
The slack added by the bounds (1e-10 of the stress scale)
covers rounding, so that a bound is never below the f computed from the closed-form
eigenvalues; it only ever costs an extra evaluation, never a missed break.
"""
import math

import numpy as np

from numba import njit

SLACK = 1e-10
#: Newton steps on the characteristic polynomial in :func:`refine_s1_s3`. From the Gershgorin
#: bounds of 196,877 random symmetric tensors whose eigenvalues are more than 0.1 m apart
#: (m the largest |entry|), the refined bound was within 0.119 m of the outer eigenvalue after 3
#: steps, 0.043 m after 4, 0.010 m after 5: 4 keeps the 0.1 m of
#: tests/test_failure.py::test_newton_refined_bounds_stay_bounds_and_tighten (3 did not: hypothesis
#: found [[0, .25, .25], [.25, 0, .25], [.25, .25, .0625]], 0.101 m). A bound only decides which
#: particles skip the eigenvalues, so the step count changes no result
NEWTON_STEPS = 4
_EPS = float(np.finfo(np.float64).eps)


@njit(cache=True, inline="always", error_model="numpy")
def mean_and_p(sxx, syy, szz, sxy, syz, sxz):
    """q = trace/3 and p = sqrt(J2/3) (so that the deviator's eigenvalues are 2p cos(.))."""
    q = (sxx + syy + szz) / 3.0
    dx = sxx - q
    dy = syy - q
    dz = szz - q
    j2 = 0.5 * (dx * dx + dy * dy + dz * dz) + sxy * sxy + syz * syz + sxz * sxz
    return q, math.sqrt(j2 / 3.0)


@njit(cache=True, inline="always", error_model="numpy")
def gershgorin(sxx, syy, szz, sxy, syz, sxz):
    """(upper bound of s1, lower bound of s3) from the Gershgorin discs."""
    axy = abs(sxy)
    ayz = abs(syz)
    axz = abs(sxz)
    rx = axy + axz
    ry = axy + ayz
    rz = ayz + axz
    hi = max(sxx + rx, syy + ry, szz + rz)
    lo = min(sxx - rx, syy - ry, szz - rz)
    return hi, lo


@njit(cache=True, inline="always", error_model="numpy")
def s1_s3_bounds(sxx, syy, szz, sxy, syz, sxz):
    """(upper bound of s1, lower bound of s3, stress scale for the slack)."""
    q, p = mean_and_p(sxx, syy, szz, sxy, syz, sxz)
    hi, lo = gershgorin(sxx, syy, szz, sxy, syz, sxz)
    hi = min(hi, q + 2.0 * p)
    lo = max(lo, q - 2.0 * p)
    return hi, lo, abs(q) + 2.0 * p


@njit(cache=True, inline="always", error_model="numpy")
def invariants(sxx, syy, szz, sxy, syz, sxz):
    """I1, I2, I3 of the symmetric tensor and its largest |entry| m; its characteristic
    polynomial is p(λ) = λ³ − I1 λ² + I2 λ − I3 = (λ − s1)(λ − s2)(λ − s3)."""
    i1 = sxx + syy + szz
    i2 = sxx * syy + syy * szz + szz * sxx - sxy * sxy - syz * syz - sxz * sxz
    i3 = (sxx * (syy * szz - syz * syz) - sxy * (sxy * szz - syz * sxz)
          + sxz * (sxy * syz - syy * sxz))
    m = max(abs(sxx), abs(syy), abs(szz), abs(sxy), abs(syz), abs(sxz))
    return i1, i2, i3, m


@njit(cache=True, inline="always", error_model="numpy")
def _newton(u, i1, i2, i3, m, sign):
    """Newton steps on p from a bound u of s1 (sign = +1, u ≥ s1) or of s3 (sign = −1, u ≤ s3).

    Beyond the outer roots p is monotone and convex (right of s1) or concave (left of s3), so in
    exact arithmetic every Newton iterate stays a bound and the step p/p' is at most the
    distance to the root. In floating point a step is taken only while p and p' are 10⁶ times
    their rounding bound (each term of p is at most t³, of p' at most 3t², t = |u| + 3m), and it
    is shortened by 10⁻⁵, more than the step's relative error (~2·10⁻⁶): the iterate cannot pass
    the root. Near a root (p at its rounding level) the loop stops where it is."""
    for _ in range(NEWTON_STEPS):
        t = abs(u) + 3.0 * m
        ep = 64.0 * _EPS * t * t * t
        edp = 64.0 * _EPS * t * t
        p = ((u - i1) * u + i2) * u - i3
        dp = (3.0 * u - 2.0 * i1) * u + i2
        if sign * p <= 1e6 * ep or dp <= 1e6 * edp:
            break
        u -= (1.0 - 1e-5) * p / dp
    return u


@njit(cache=True, inline="always", error_model="numpy")
def refine_s1_s3(sxx, syy, szz, sxy, syz, sxz, hi, lo):
    """Tighter (hi ≥ s1, lo ≤ s3) from given bounds, by Newton steps on the characteristic
    polynomial (no eigenvalues, no trigonometry); unchanged outside entries of 1e-90 .. 1e90."""
    i1, i2, i3, m = invariants(sxx, syy, szz, sxy, syz, sxz)
    if not (1e-90 < m < 1e90):  # cubes would under/overflow (stresses in Pa are ~1e0 .. 1e10)
        return hi, lo
    return _newton(hi, i1, i2, i3, m, 1.0), _newton(lo, i1, i2, i3, m, -1.0)
