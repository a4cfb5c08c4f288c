"""Cell-list neighbour search (numba, deterministic).

- `cell_list_pairs(x, r, margin)`: all pairs i < j with |x_i - x_j| <= r_i + r_j + margin.
- `neighbour_list(x, r, margin, half=False)`: the same as a CSR list (start, nbr), both
  directions by default, for per-particle gather kernels (no scatter races under prange).

The grid uses cubic cells of edge >= 2 max(r) + margin over the bounding box of x; the edge is
enlarged when the box would need more than `max_cells` cells (very sparse sets).
"""
from __future__ import annotations

import numpy as np

from ._kernels import bin_particles, csr_to_pairs, grid_dims, neighbour_csr

__all__ = ["cell_list_pairs", "neighbour_list", "bin_particles", "grid_dims"]


def _prep(x, r, margin):
    x = np.ascontiguousarray(x, dtype=np.float64)
    r = np.ascontiguousarray(r, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"x must have shape (n, 3), got {x.shape}")
    if r.shape != (x.shape[0],):
        raise ValueError(f"r must have shape ({x.shape[0]},), got {r.shape}")
    margin = float(margin)
    if not margin >= 0.0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    return x, r, margin


def _max_cells(n):
    return int(max(4 * n, 4096))


def neighbour_list(x, r, margin, half=False):
    """CSR list (start int64[n+1], nbr int64[m]) of j with |x_i-x_j| <= r_i + r_j + margin,
    j != i (and j > i when half). Neighbours of i: nbr[start[i]:start[i+1]], ascending."""
    x, r, margin = _prep(x, r, margin)
    return neighbour_csr(x, r, margin, bool(half), _max_cells(len(r)))


def cell_list_pairs(x, r, margin=0.0):
    """All pairs (i, j), i < j, with |x_i - x_j| <= r_i + r_j + margin.

    Returns two int64 arrays sorted by i then j.
    """
    x, r, margin = _prep(x, r, margin)
    if len(r) < 2:
        e = np.zeros(0, dtype=np.int64)
        return e, e.copy()
    start, nbr = neighbour_csr(x, r, margin, True, _max_cells(len(r)))
    return csr_to_pairs(start, nbr)
