"""Diagnostic kernels (f per bond, principal stresses per bond): compiled on first use, apart
from the per-step check kernel, so that a run that never asks for them does not load them."""
import math

from numba import njit, prange, types

from nldem.failure._kernels import _F3, _I1, _P, bond_tensor
from nldem.failure.principal import principal_stresses
from nldem.failure.surface import FN_TYPE


@njit(types.void(_I1, _I1, _I1, _F3, _P, FN_TYPE, types.float64[::1]), cache=True,
      parallel=True, error_model="numpy")
def values_kernel(bi, bj, intact, sigma, params, fn, out):
    """out[b] = f of bond b (NaN for broken bonds); no bound shortcut."""
    for b in prange(bi.shape[0]):
        if intact[b] == 0:
            out[b] = math.nan
            continue
        sxx, syy, szz, sxy, syz, sxz = bond_tensor(sigma, bi[b], bj[b])
        s1, s2, s3 = principal_stresses(sxx, syy, szz, sxy, syz, sxz)
        out[b] = fn(s1, s2, s3, params)


@njit(types.void(_I1, _I1, _F3, types.float64[:, ::1]), cache=True, parallel=True,
      error_model="numpy")
def bond_principal_kernel(bi, bj, sigma, out):
    """out[b] = (s1, s2, s3) of the bond tensor of every bond."""
    for b in prange(bi.shape[0]):
        sxx, syy, szz, sxy, syz, sxz = bond_tensor(sigma, bi[b], bj[b])
        s1, s2, s3 = principal_stresses(sxx, syy, szz, sxy, syz, sxz)
        out[b, 0] = s1
        out[b, 1] = s2
        out[b, 2] = s3
