"""Memory order of the particles: a Morton (Z-order) space-filling curve.

Particles close in space get close indices, so the bonds of neighbouring particles (sorted by
(i, j)) read neighbouring rows of the particle arrays: the kernels' gathers of x, v, ω, σ stay in
cache. A packing's own order (insertion order of the generator, or a user's file) is random in
space; at 160,000 spheres the particle arrays outgrow the per-core cache.
"""
from __future__ import annotations

import numpy as np

BITS = 21  # bits per axis: 3 × 21 = 63 bits of a uint64 code


def _spread(v: np.ndarray) -> np.ndarray:
    """Insert two zero bits between each of the low 21 bits of v (uint64)."""
    v = v & np.uint64(0x1FFFFF)
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
    return v


def morton_codes(x: np.ndarray) -> np.ndarray:
    """uint64 Z-order codes of points x [n, 3] quantised on a 2²¹ grid over their bounding box."""
    x = np.asarray(x, dtype=np.float64)
    lo = x.min(axis=0)
    span = float(np.max(x.max(axis=0) - lo)) or 1.0
    q = np.floor((x - lo) / span * (2**BITS - 1)).astype(np.uint64)
    return (_spread(q[:, 0]) << np.uint64(2)) | (_spread(q[:, 1]) << np.uint64(1)) | _spread(q[:, 2])


def spatial_order(x: np.ndarray) -> np.ndarray:
    """Permutation (int64) that sorts points along the Morton curve; ties keep input order."""
    if len(x) == 0:
        return np.zeros(0, dtype=np.int64)
    return np.argsort(morton_codes(x), kind="stable").astype(np.int64)
