"""Bond break-check kernels. Arrays and scalars in, arrays out; no Python orchestration.

The yield function ``fn`` and its ``bound`` arrive as numba first-class function values with the
fixed signatures of :mod:`nldem.failure.surface` (FN_TYPE, BOUND_TYPE): these kernels are
compiled once, cached on disk (cache=True), and serve every surface, including user surfaces
registered at run time.
"""
from numba import njit, prange, types

from nldem.failure.principal import principal_stresses
from nldem.failure.surface import BOUND_TYPE, FN_TYPE

_I1 = types.int64[::1]
_F3 = types.float64[:, :, ::1]
_P = types.float64[::1]
_U1 = types.uint8[::1]


@njit(cache=True, inline="always", error_model="numpy")
def bond_tensor(sigma, i, j):
    """Symmetric part of the bond tensor sigma_b = (sigma_i + sigma_j)/2 (seed Eq. 5), as the six
    components (sxx, syy, szz, sxy, syz, sxz)."""
    sxx = 0.5 * (sigma[i, 0, 0] + sigma[j, 0, 0])
    syy = 0.5 * (sigma[i, 1, 1] + sigma[j, 1, 1])
    szz = 0.5 * (sigma[i, 2, 2] + sigma[j, 2, 2])
    sxy = 0.25 * (sigma[i, 0, 1] + sigma[i, 1, 0] + sigma[j, 0, 1] + sigma[j, 1, 0])
    syz = 0.25 * (sigma[i, 1, 2] + sigma[i, 2, 1] + sigma[j, 1, 2] + sigma[j, 2, 1])
    sxz = 0.25 * (sigma[i, 0, 2] + sigma[i, 2, 0] + sigma[j, 0, 2] + sigma[j, 2, 0])
    return sxx, syy, szz, sxy, syz, sxz


@njit(types.void(_I1, _I1, _I1, _F3, _P, FN_TYPE, BOUND_TYPE, _U1),
      cache=True, parallel=True, error_model="numpy")
def check_kernel(bi, bj, intact, sigma, params, fn, bound, flag):
    """flag[b] = 1 where intact bond b reaches f >= 0, else 0. Bonds with bound < 0 skip the
    eigenvalues."""
    for b in prange(bi.shape[0]):
        flag[b] = 0
        if intact[b] == 0:
            continue
        sxx, syy, szz, sxy, syz, sxz = bond_tensor(sigma, bi[b], bj[b])
        if bound(sxx, syy, szz, sxy, syz, sxz, params) < 0.0:
            continue
        s1, s2, s3 = principal_stresses(sxx, syy, szz, sxy, syz, sxz)
        if fn(s1, s2, s3, params) >= 0.0:
            flag[b] = 1
