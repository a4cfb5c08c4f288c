"""Pair physics shared by the bond, contact and wall kernels: small scalar functions.

Every function here takes and returns scalars and 3-tuples ``(x, y, z)`` only — no arrays, no
indexing — so each is testable on its own (:func:`nldem.testing.pair_rig`) and is what a GPU
backend would compile. The kernels read a pair's state from their arrays, call these, and store.

Conventions: the normal n points from j to i; a_i, a_j are the lengths from the centres to the
contact point (a_i + a_j = d for two spheres; a_j = 0 for a wall, whose contact point is on the
plane); velocities are those of the contact point on i relative to the one on j; forces are
those on i (j receives the opposite). A wall is "particle j" with infinite mass and no spin.

Inlining: the functions that return flat tuples are inlined into the kernels at numba's IR level
(``inline="always"``; without it the bond kernel was 11% slower, 3.70 against 3.33 ms at 12,000
spheres); those that return nested tuples (``(d, n)``, ``(dvn, dvt)``, …) are not, since numba
0.68's parfor array analysis fails on them inside ``prange`` ("Dimension mismatch"); LLVM inlines
those.
"""
from __future__ import annotations

import math

from numba import njit

from ._vec import FASTMATH, cross, dot, rotate_about_cs, rotate_minimal

#: effective mass of a sphere's contact point in tangential motion, rolling included, as a
#: fraction of its mass: m / (1 + m R² / I) with I = 0.4 m R², i.e. 2/7
TANGENTIAL_MASS = 2.0 / 7.0


# --------------------------------------------------------------------------- kinematics
@njit(cache=True, fastmath=FASTMATH)
def pair_frame(xi, xj):
    """Centre distance d [m] and unit normal n = (x_i − x_j)/d of two centres (3-tuples)."""
    dxx = xi[0] - xj[0]
    dxy = xi[1] - xj[1]
    dxz = xi[2] - xj[2]
    d = math.sqrt(dxx * dxx + dxy * dxy + dxz * dxz)
    inv_d = 1.0 / d
    return d, (dxx * inv_d, dxy * inv_d, dxz * inv_d)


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
def mean_spin(wi, wj, n, dt):
    """cos, sin of the pair's mean spin about n over the step, ½(ω_i + ω_j)·n Δt."""
    spin = 0.5 * dot(wi[0] + wj[0], wi[1] + wj[1], wi[2] + wj[2], n[0], n[1], n[2]) * dt
    return cos_sin_small(spin)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def carry(h, o, n, cs, sn):
    """A history vector h carried into the new frame: the minimal rotation taking the old normal
    o onto n, then the pair's spin about n (cos, sin)."""
    vx, vy, vz = rotate_minimal(h[0], h[1], h[2], o[0], o[1], o[2], n[0], n[1], n[2])
    return rotate_about_cs(vx, vy, vz, n[0], n[1], n[2], cs, sn)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def tangential_part(h, n):
    """h − (h·n) n: the part of h in the contact plane."""
    hn = dot(h[0], h[1], h[2], n[0], n[1], n[2])
    return h[0] - hn * n[0], h[1] - hn * n[1], h[2] - hn * n[2]


@njit(cache=True, fastmath=FASTMATH)
def contact_velocity(vi, wi, vj, wj, n, ai, aj):
    """Normal part and tangential vector of the contact point's relative velocity
    Δv = (v_i + ω_i × (−a_i n)) − (v_j + ω_j × (a_j n)) [m/s]."""
    cix, ciy, ciz = cross(wi[0], wi[1], wi[2], -n[0] * ai, -n[1] * ai, -n[2] * ai)
    cjx, cjy, cjz = cross(wj[0], wj[1], wj[2], n[0] * aj, n[1] * aj, n[2] * aj)
    dvx = vi[0] + cix - vj[0] - cjx
    dvy = vi[1] + ciy - vj[1] - cjy
    dvz = vi[2] + ciz - vj[2] - cjz
    dvn = dot(dvx, dvy, dvz, n[0], n[1], n[2])
    return dvn, (dvx - dvn * n[0], dvy - dvn * n[1], dvz - dvn * n[2])


# --------------------------------------------------------------------------- springs
@njit(cache=True, inline="always", fastmath=FASTMATH)
def spring_increment(h, k, u, dt):
    """Incremental spring: h − k u Δt, for a history force h [N], stiffness k [N/m] and the
    relative velocity u [m/s] it resists (the same for moments: [N m], [N m/rad], [rad/s])."""
    return h[0] - k * u[0] * dt, h[1] - k * u[1] * dt, h[2] - k * u[2] * dt


@njit(cache=True, fastmath=FASTMATH)
def clip_magnitude(h, hmax):
    """h scaled down to |h| = hmax when longer (on the vector's magnitude, so the clip does not
    depend on a choice of axes); returns (h, clipped). hmax ≥ 0."""
    h2 = h[0] * h[0] + h[1] * h[1] + h[2] * h[2]
    if h2 > hmax * hmax:
        sc = hmax / math.sqrt(h2)
        return (h[0] * sc, h[1] * sc, h[2] * sc), True
    return h, False


@njit(cache=True, fastmath=FASTMATH)
def frictional_spring(h, kt, dvt, dt, fn, mu):
    """Tangential spring of a frictional contact: increment by −k_t Δv_t Δt, then the Coulomb
    cap |F_t| ≤ μ F_n. Returns (F_t [N], sliding)."""
    return clip_magnitude(spring_increment(h, kt, dvt, dt), mu * fn)


# --------------------------------------------------------------------------- contact laws
@njit(cache=True, inline="always", fastmath=FASTMATH)
def hertz_mindlin(estar, gstar, rstar, ov):
    """Hertz–Mindlin: normal force (4/3) E* √R* δ^{3/2} [N], its tangent stiffness
    2 E* √(R* δ) [N/m] and the tangential stiffness 8 G* √(R* δ) [N/m], for overlap δ > 0."""
    root = math.sqrt(rstar * ov)
    return 4.0 / 3.0 * estar * math.sqrt(rstar) * ov**1.5, 2.0 * estar * root, 8.0 * gstar * root


# --------------------------------------------------------------------------- damping
@njit(cache=True, inline="always", fastmath=FASTMATH)
def dashpot_coefficients(gamma, mstar, kn, kt):
    """Viscous coefficients [N s/m]: c_n = 2γ√(m* k_n), c_t = 2γ√((2/7) m* k_t) (2/7 m*: the
    tangential effective mass, :data:`TANGENTIAL_MASS`)."""
    return (2.0 * gamma * math.sqrt(mstar * kn),
            2.0 * gamma * math.sqrt(TANGENTIAL_MASS * mstar * kt))


@njit(cache=True, inline="always", fastmath=FASTMATH)
def dashpot(cn, ct, dvn, dvt, n):
    """Viscous force on i [N]: −c_n Δv_n n − c_t Δv_t."""
    fn = -cn * dvn
    return fn * n[0] - ct * dvt[0], fn * n[1] - ct * dvt[1], fn * n[2] - ct * dvt[2]


# --------------------------------------------------------------------------- torques
@njit(cache=True, fastmath=FASTMATH)
def lever_torques(n, ai, aj, q):
    """Torques on i and on j [N m] of a force q on i (−q on j) at the contact point:
    (−a_i n) × q and (a_j n) × (−q)."""
    ti = cross(-n[0] * ai, -n[1] * ai, -n[2] * ai, q[0], q[1], q[2])
    tj = cross(n[0] * aj, n[1] * aj, n[2] * aj, -q[0], -q[1], -q[2])
    return ti, tj


# --------------------------------------------------------------------------- small vector ops
@njit(cache=True, inline="always")
def add3(a, b):
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


@njit(cache=True, inline="always")
def scale3(s, a):
    return s * a[0], s * a[1], s * a[2]


# --------------------------------------------------------------------------- energy
@njit(cache=True, inline="always", fastmath=FASTMATH)
def body_power(f, ti, tj, vi, wi, vj, wj):
    """Power [W] that a pair element's force f on i (−f on j) and torques ti on i, tj on j
    deliver to the two bodies: f·(v_i − v_j) + t_i·ω_i + t_j·ω_j. The work done on the element
    over a step is −½ Δt (P_old + P_new) with the step's velocities (trapezoidal in the force:
    ½ k δ² for a linear spring)."""
    return (f[0] * (vi[0] - vj[0]) + f[1] * (vi[1] - vj[1]) + f[2] * (vi[2] - vj[2])
            + ti[0] * wi[0] + ti[1] * wi[1] + ti[2] * wi[2]
            + tj[0] * wj[0] + tj[1] * wj[1] + tj[2] * wj[2])


@njit(cache=True, inline="always", fastmath=FASTMATH)
def spring_energy(f, k):
    """½ |f|² / k [J]: the energy a linear spring of stiffness k [N/m] holds at force f [N]."""
    if k <= 0.0:
        return 0.0
    return 0.5 * (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]) / k


@njit(cache=True, inline="always", fastmath=FASTMATH)
def sub3(a, b):
    return a[0] - b[0], a[1] - b[1], a[2] - b[2]
