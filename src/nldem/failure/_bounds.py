"""Eigenvalue-free bounds on the principal stresses (scalar, numba-jitted), for surface bounds.

With q = I1/3 and p = sqrt(J2/3), the principal stresses are q + 2p cos(theta - 2 pi k/3), so
s1 <= q + 2p and s3 >= q - 2p; Gershgorin discs give s1 <= max_i(a_ii + sum_j |a_ij|) and
s3 >= min_i(a_ii - sum_j |a_ij|). The slack added by the bounds (1e-10 of the stress scale)
covers rounding, so that a bound is never below the f computed from the closed-form
eigenvalues; it only ever costs an extra evaluation, never a missed break.
"""
import math

from numba import njit

SLACK = 1e-10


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
