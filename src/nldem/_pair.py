"""Kinematics of one interacting pair (i, j), shared by the bond and the contact kernels.

Conventions: the normal n points from j to i; a_i, a_j are the lengths from the centres to the
contact point (a_i + a_j = d); velocities are those of the contact point on i relative to the
one on j. Inline numba functions on scalars (no arrays allocated).
"""
from __future__ import annotations

import math

from numba import njit

from ._vec import FASTMATH, cross, dot, rotate_about_cs, rotate_minimal


@njit(cache=True, inline="always", fastmath=FASTMATH)
def pair_normal(x, i, j):
    """Centre distance d [m] and unit normal n = (x_i − x_j)/d."""
    dxx = x[i, 0] - x[j, 0]
    dxy = x[i, 1] - x[j, 1]
    dxz = x[i, 2] - x[j, 2]
    d = math.sqrt(dxx * dxx + dxy * dxy + dxz * dxz)
    inv_d = 1.0 / d
    return d, dxx * inv_d, dxy * inv_d, dxz * inv_d


@njit(cache=True, inline="always", fastmath=FASTMATH)
def cos_sin_small(a):
    """cos a, sin a; Taylor series to a⁸ / a⁹ below |a| = 0.01 rad (error < 1e-22; the per-step
    spin of a pair is ~1e-4 rad), math.cos / math.sin above."""
    if abs(a) < 0.01:
        a2 = a * a
        c = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 * (1.0 / 720.0 - a2 / 40320.0)))
        s = a * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 * (1.0 / 5040.0 - a2 / 362880.0))))
        return c, s
    return math.cos(a), math.sin(a)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def pair_spin(w, i, j, nx, ny, nz, dt):
    """cos, sin of the pair's mean spin about n over the step, ½(ω_i + ω_j)·n Δt."""
    spin = 0.5 * dot(w[i, 0] + w[j, 0], w[i, 1] + w[j, 1], w[i, 2] + w[j, 2], nx, ny, nz) * dt
    return cos_sin_small(spin)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def carry(vx, vy, vz, ox, oy, oz, nx, ny, nz, cs, sn):
    """A history vector carried into the new frame: the minimal rotation taking the old normal o
    onto n, then the pair's spin about n (cos, sin)."""
    vx, vy, vz = rotate_minimal(vx, vy, vz, ox, oy, oz, nx, ny, nz)
    return rotate_about_cs(vx, vy, vz, nx, ny, nz, cs, sn)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def contact_velocity(v, w, i, j, nx, ny, nz, ai, aj):
    """Normal part and tangential vector of the contact point's relative velocity
    Δv = (v_i + ω_i × (−a_i n)) − (v_j + ω_j × (a_j n))."""
    cix, ciy, ciz = cross(w[i, 0], w[i, 1], w[i, 2], -nx * ai, -ny * ai, -nz * ai)
    cjx, cjy, cjz = cross(w[j, 0], w[j, 1], w[j, 2], nx * aj, ny * aj, nz * aj)
    dvx = v[i, 0] + cix - v[j, 0] - cjx
    dvy = v[i, 1] + ciy - v[j, 1] - cjy
    dvz = v[i, 2] + ciz - v[j, 2] - cjz
    dvn = dot(dvx, dvy, dvz, nx, ny, nz)
    return dvn, dvx - dvn * nx, dvy - dvn * ny, dvz - dvn * nz


@njit(cache=True, inline="always", fastmath=FASTMATH)
def lever_torques(nx, ny, nz, ai, aj, qx, qy, qz):
    """Torques on i and on j of a force q on i (−q on j) acting at the contact point:
    (−a_i n) × q and (a_j n) × (−q)."""
    c1x, c1y, c1z = cross(-nx * ai, -ny * ai, -nz * ai, qx, qy, qz)
    c2x, c2y, c2z = cross(nx * aj, ny * aj, nz * aj, -qx, -qy, -qz)
    return c1x, c1y, c1z, c2x, c2y, c2z
