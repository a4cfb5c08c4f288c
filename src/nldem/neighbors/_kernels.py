"""Numba cell-list kernels: binning, pair search, Verlet (CSR) neighbour lists.

All kernels take NumPy arrays and scalars only. Index arrays are int64. Results are
deterministic: they do not depend on the number of threads (every parallel loop writes
only its own slots, and per-particle neighbour order follows a fixed cell / particle order).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True)
def grid_dims(lo, hi, cell, max_cells):
    """Cells per axis for a box [lo, hi] with cell edge >= cell; the cell edge is enlarged
    until the total number of cells is <= max_cells. Returns (dims int64[3], edge float)."""
    dims = np.empty(3, dtype=np.int64)
    edge = cell
    while True:
        tot = 1.0
        for a in range(3):
            q = np.floor((hi[a] - lo[a]) / edge) + 1.0
            if q < 1.0:
                q = 1.0
            tot *= q
            dims[a] = int(min(q, 4.0e18))
        if tot <= max_cells:
            break
        edge *= 1.26
    return dims, edge


@njit(cache=True)
def bin_particles(x, lo, edge, dims):
    """Counting sort of particles into cells.

    Returns (cell_of int64[n], cell_start int64[ncell+1], cell_items int64[n]); the particles of
    cell c are cell_items[cell_start[c]:cell_start[c+1]] in increasing index order.
    """
    n = x.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    cell_of = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = np.empty(3, dtype=np.int64)
        for a in range(3):
            k = int(np.floor((x[i, a] - lo[a]) / edge))
            if k < 0:
                k = 0
            elif k >= dims[a]:
                k = dims[a] - 1
            c[a] = k
        cell_of[i] = (c[0] * dims[1] + c[1]) * dims[2] + c[2]
    counts = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        counts[cell_of[i] + 1] += 1
    for c in range(ncell):
        counts[c + 1] += counts[c]
    cell_start = counts.copy()
    fill = counts[:-1].copy()
    items = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell_of[i]
        items[fill[c]] = i
        fill[c] += 1
    return cell_of, cell_start, items


@njit(cache=True, inline="always")
def _cell_coords(c, dims):
    cz = c % dims[2]
    t = c // dims[2]
    cy = t % dims[1]
    cx = t // dims[1]
    return cx, cy, cz


@njit(parallel=True, cache=True)
def _count_neighbours(x, r, margin, dims, cell_of, cell_start, items, half):
    n = x.shape[0]
    cnt = np.zeros(n, dtype=np.int64)
    for i in prange(n):
        cx, cy, cz = _cell_coords(cell_of[i], dims)
        k = 0
        for ax in range(max(cx - 1, 0), min(cx + 2, dims[0])):
            for ay in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                for az in range(max(cz - 1, 0), min(cz + 2, dims[2])):
                    c = (ax * dims[1] + ay) * dims[2] + az
                    for q in range(cell_start[c], cell_start[c + 1]):
                        j = items[q]
                        if j == i or (half and j < i):
                            continue
                        dx = x[i, 0] - x[j, 0]
                        dy = x[i, 1] - x[j, 1]
                        dz = x[i, 2] - x[j, 2]
                        s = r[i] + r[j] + margin
                        if dx * dx + dy * dy + dz * dz <= s * s:
                            k += 1
        cnt[i] = k
    return cnt


@njit(parallel=True, cache=True)
def _fill_neighbours(x, r, margin, dims, cell_of, cell_start, items, half, start, out):
    n = x.shape[0]
    for i in prange(n):
        cx, cy, cz = _cell_coords(cell_of[i], dims)
        k = start[i]
        for ax in range(max(cx - 1, 0), min(cx + 2, dims[0])):
            for ay in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                for az in range(max(cz - 1, 0), min(cz + 2, dims[2])):
                    c = (ax * dims[1] + ay) * dims[2] + az
                    for q in range(cell_start[c], cell_start[c + 1]):
                        j = items[q]
                        if j == i or (half and j < i):
                            continue
                        dx = x[i, 0] - x[j, 0]
                        dy = x[i, 1] - x[j, 1]
                        dz = x[i, 2] - x[j, 2]
                        s = r[i] + r[j] + margin
                        if dx * dx + dy * dy + dz * dz <= s * s:
                            out[k] = j
                            k += 1
        # insertion sort of this particle's segment: ascending j
        a = start[i]
        b = start[i + 1]
        for p in range(a + 1, b):
            v = out[p]
            q = p - 1
            while q >= a and out[q] > v:
                out[q + 1] = out[q]
                q -= 1
            out[q + 1] = v


@njit(cache=True)
def neighbour_csr(x, r, margin, half, max_cells):
    """CSR neighbour list of all j with |x_i - x_j| <= r_i + r_j + margin.

    half=True keeps only j > i (each pair once). Returns (start int64[n+1], nbr int64[m]); the
    neighbours of i are nbr[start[i]:start[i+1]], sorted ascending.
    """
    n = x.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    if n == 0:
        return start, np.zeros(0, dtype=np.int64)
    lo = np.empty(3)
    hi = np.empty(3)
    for a in range(3):
        lo[a] = x[:, a].min()
        hi[a] = x[:, a].max()
    rmax = r.max()
    cell = 2.0 * rmax + margin
    if cell <= 0.0:
        cell = 1e-300
    dims, edge = grid_dims(lo, hi, cell, max_cells)
    cell_of, cell_start, items = bin_particles(x, lo, edge, dims)
    cnt = _count_neighbours(x, r, margin, dims, cell_of, cell_start, items, half)
    for i in range(n):
        start[i + 1] = start[i] + cnt[i]
    out = np.empty(start[n], dtype=np.int64)
    _fill_neighbours(x, r, margin, dims, cell_of, cell_start, items, half, start, out)
    return start, out


@njit(cache=True)
def csr_to_pairs(start, nbr):
    """Expand a half CSR list into (i, j) arrays (sorted by i then j)."""
    n = start.shape[0] - 1
    m = nbr.shape[0]
    ii = np.empty(m, dtype=np.int64)
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            ii[k] = i
    return ii, nbr.copy()
