"""Closed-form principal stresses of a symmetric 3x3 tensor (stresses positive in tension).

Algorithm (after Scherzinger & Dohrmann 2008, "A robust algorithm for finding the eigenvalues
and eigenvectors of 3x3 symmetric matrices"):

1. scale the tensor by its largest entry (no overflow/underflow at any magnitude) and remove the
   mean stress q;
2. from the invariants J2, J3 of the deviator and the Lode angle, compute in closed form only the
   *most distinct* eigenvalue (the largest when the Lode angle is <= pi/6, else the smallest). It
   is separated from the other two by at least sqrt(3)/2 of their spread scale, so it is
   well conditioned;
3. its eigenvector is the best-conditioned cross product of two rows of (B - lambda I); the
   remaining pair follows from the 2x2 projection of B on the orthogonal plane, solved with the
   stable (mean +/- hypot) formula.

The plain trigonometric formula loses about half the digits (errors ~ sqrt(eps) * |sigma|) when
two eigenvalues nearly coincide; this one stays at a few eps * |sigma| for every tensor, including
exactly repeated, nearly repeated and zero tensors. Cost: one acos, one cos, four sqrt.
Non-finite input gives NaN.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

_TWO_PI_3 = 2.0 * math.pi / 3.0


@njit(cache=True, error_model="numpy")
def principal_stresses(sxx, syy, szz, sxy, syz, sxz):
    """Principal values (s1 >= s2 >= s3) of the symmetric tensor
    [[sxx, sxy, sxz], [sxy, syy, syz], [sxz, syz, szz]]. Scalar, numba-jitted."""
    m = max(abs(sxx), abs(syy), abs(szz), abs(sxy), abs(syz), abs(sxz))
    if not (m < math.inf):  # NaN or inf somewhere
        return math.nan, math.nan, math.nan
    if m == 0.0:
        return 0.0, 0.0, 0.0
    if 1e-100 < m < 1e100:  # squares can neither overflow nor underflow: no scaling
        m = 1.0
        a11, a22, a33, a12, a23, a13 = sxx, syy, szz, sxy, syz, sxz
    else:
        a11 = sxx / m
        a22 = syy / m
        a33 = szz / m
        a12 = sxy / m
        a23 = syz / m
        a13 = sxz / m
    q = (a11 + a22 + a33) / 3.0
    b11 = a11 - q
    b22 = a22 - q
    b33 = a33 - q
    off = a12 * a12 + a23 * a23 + a13 * a13
    j2 = 0.5 * (b11 * b11 + b22 * b22 + b33 * b33) + off
    if j2 <= 1e-28 * (q * q + off + a11 * a11 + a22 * a22 + a33 * a33):
        # isotropic to ~1e-14 of the tensor's scale (below that the deviator is rounding noise)
        s = q * m
        return s, s, s
    p = math.sqrt(j2 / 3.0)
    # scale the deviator by p (entries O(1)), so that everything below is well scaled
    ip = 1.0 / p
    b11 *= ip
    b22 *= ip
    b33 *= ip
    c12 = a12 * ip
    c23 = a23 * ip
    c13 = a13 * ip
    det = (b11 * (b22 * b33 - c23 * c23)
           - c12 * (c12 * b33 - c23 * c13)
           + c13 * (c12 * c23 - b22 * c13))
    r = 0.5 * det
    if r > 1.0:
        r = 1.0
    elif r < -1.0:
        r = -1.0
    theta = math.acos(r) / 3.0
    if r >= 0.0:  # theta <= pi/6: the largest eigenvalue is the most distinct one
        lam = 2.0 * math.cos(theta)
        largest_first = True
    else:  # the smallest one is
        lam = 2.0 * math.cos(theta + _TWO_PI_3)
        largest_first = False
    # rows of M = B/p - lam I
    m11 = b11 - lam
    m22 = b22 - lam
    m33 = b33 - lam
    # cross products of row pairs; the eigenvector is the best-conditioned one
    # r1 = (m11, c12, c13), r2 = (c12, m22, c23), r3 = (c13, c23, m33)
    x1 = c12 * c23 - c13 * m22
    y1 = c13 * c12 - m11 * c23
    z1 = m11 * m22 - c12 * c12
    n1 = x1 * x1 + y1 * y1 + z1 * z1
    x2 = c12 * m33 - c13 * c23
    y2 = c13 * c13 - m11 * m33
    z2 = m11 * c23 - c12 * c13
    n2 = x2 * x2 + y2 * y2 + z2 * z2
    x3 = m22 * m33 - c23 * c23
    y3 = c23 * c13 - c12 * m33
    z3 = c12 * c23 - m22 * c13
    n3 = x3 * x3 + y3 * y3 + z3 * z3
    if n1 >= n2 and n1 >= n3:
        vx, vy, vz, nn = x1, y1, z1, n1
    elif n2 >= n3:
        vx, vy, vz, nn = x2, y2, z2, n2
    else:
        vx, vy, vz, nn = x3, y3, z3, n3
    if not nn > 1e-6:  # cannot happen for a well-separated lam; plain formula as a fallback
        sp = p * m
        q *= m
        return (q + sp * 2.0 * math.cos(theta), q + sp * 2.0 * math.cos(theta - _TWO_PI_3),
                q + sp * 2.0 * math.cos(theta + _TWO_PI_3))
    inv = 1.0 / math.sqrt(nn)
    vx *= inv
    vy *= inv
    vz *= inv
    # orthonormal basis (u, w) of the plane orthogonal to v
    if abs(vx) > abs(vy):
        t = 1.0 / math.sqrt(vx * vx + vz * vz)
        ux, uy, uz = -vz * t, 0.0, vx * t
    else:
        t = 1.0 / math.sqrt(vy * vy + vz * vz)
        ux, uy, uz = 0.0, vz * t, -vy * t
    wx = vy * uz - vz * uy
    wy = vz * ux - vx * uz
    wz = vx * uy - vy * ux
    # 2x2 projection of B/p on (u, w)
    bux = b11 * ux + c12 * uy + c13 * uz
    buy = c12 * ux + b22 * uy + c23 * uz
    buz = c13 * ux + c23 * uy + b33 * uz
    bwx = b11 * wx + c12 * wy + c13 * wz
    bwy = c12 * wx + b22 * wy + c23 * wz
    bwz = c13 * wx + c23 * wy + b33 * wz
    d11 = ux * bux + uy * buy + uz * buz
    d22 = wx * bwx + wy * bwy + wz * bwz
    d12 = 0.5 * ((ux * bwx + uy * bwy + uz * bwz) + (wx * bux + wy * buy + wz * buz))
    mean = 0.5 * (d11 + d22)
    hd = 0.5 * (d11 - d22)
    rad = math.sqrt(hd * hd + d12 * d12)  # entries are O(1): no overflow
    hi = mean + rad
    lo = mean - rad
    if largest_first:
        e1, e2, e3 = lam, hi, lo
        if e2 > e1:  # only by rounding
            e2 = e1
    else:
        e1, e2, e3 = hi, lo, lam
        if e2 < e3:
            e2 = e3
    sp = p * m
    q *= m
    return q + e1 * sp, q + e2 * sp, q + e3 * sp


@njit(cache=True, parallel=True, error_model="numpy")
def principal_stresses_tensors(sigma):
    """Principal stresses of every tensor of ``sigma[n, 3, 3]`` (symmetric part) -> ``[n, 3]``,
    descending per row."""
    n = sigma.shape[0]
    out = np.empty((n, 3))
    for k in prange(n):
        s1, s2, s3 = principal_stresses(
            sigma[k, 0, 0], sigma[k, 1, 1], sigma[k, 2, 2],
            0.5 * (sigma[k, 0, 1] + sigma[k, 1, 0]),
            0.5 * (sigma[k, 1, 2] + sigma[k, 2, 1]),
            0.5 * (sigma[k, 0, 2] + sigma[k, 2, 0]))
        out[k, 0] = s1
        out[k, 1] = s2
        out[k, 2] = s3
    return out
