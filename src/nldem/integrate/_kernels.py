"""Symplectic Euler with optional Cundall local damping (DESIGN §1.12).

v ← v + Δt (F − α |F| sgn v)/m + Δt g ; x ← x + Δt v ; ω ← ω + Δt (T − α |T| sgn ω)/I, with α the local
damping coefficient (0 = off). Scalar inertia I (spheres).
"""
from __future__ import annotations

import math

from numba import njit, prange


@njit(parallel=True, cache=True)
def symplectic_euler(x, v, w, f, t, m, inertia, dt, alpha, gravity):
    n = x.shape[0]
    for i in prange(n):
        im = dt / m[i]
        ii = dt / inertia[i]
        for c in range(3):
            fc = f[i, c]
            tc = t[i, c]
            if alpha != 0.0:
                fc -= alpha * abs(fc) * math.copysign(1.0, v[i, c]) if v[i, c] != 0.0 else 0.0
                tc -= alpha * abs(tc) * math.copysign(1.0, w[i, c]) if w[i, c] != 0.0 else 0.0
            v[i, c] += fc * im + gravity[c] * dt
            x[i, c] += v[i, c] * dt
            w[i, c] += tc * ii


@njit(parallel=True, cache=True)
def kinetic_energy(v, w, m, inertia):
    """½ Σ (m v² + I ω²) [J]."""
    e = 0.0
    for i in prange(v.shape[0]):
        e += 0.5 * (m[i] * (v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2)
                    + inertia[i] * (w[i, 0] ** 2 + w[i, 1] ** 2 + w[i, 2] ** 2))
    return e
