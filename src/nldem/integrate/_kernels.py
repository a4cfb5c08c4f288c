"""Symplectic Euler with viscous damping made stable by a partly implicit treatment, and
optional Cundall local damping (DESIGN §1.12).

Explicit damping forces F_d = −Σ_c C_c (v_i − v_j) limit the time step once a particle has many
critically damped contacts: stability needs a = Δt λ(D_i)/m < 2, with D_i = Σ_c C_c the
particle's damping matrix (gathered with the forces). Only the excess over a_lim (default
:data:`A_LIM` = 0.5, ``solver.explicit_damping_limit``) is taken at the new time level, in the
particle's own velocity:

    (m I + Δt θ D_i) v_i⁺ = m v_i + Δt (F_i + θ D_i v_i)  ⇔  v_i⁺ = v_i + Δt (m I + Δt θ D_i)⁻¹ F_i

with θ = max(0, 1 − a_lim m / (Δt g_i)), g_i ≥ λ_max(D_i) a Gershgorin bound, and F_i the total
force (elastic + damping at the old velocity + gravity m g). The explicit remainder has a ≤ a_lim,
and the implicit part is unconditionally stable (one damper: the relative velocity is multiplied
by (1 − a)/(1 + a)). With a small enough time step θ = 0 and the scheme is plain symplectic
Euler; otherwise the implicit part adds Δt θ D to the inertia of accelerating rigid motion (a
mass-scaling effect, harmless in quasi-static tests). Statics are unchanged. Rotations likewise
with I_i and the rotational damping matrix. Then x ← x + Δt v⁺.
Local damping: F ← F − α |F| sgn v, component-wise, before the solve.
"""
from __future__ import annotations

import math

from numba import njit, prange

from .._vec import FASTMATH

#: default of the largest explicit damping number Δt λ(D)/m kept explicit (stable below 2), the
#: config's ``solver.explicit_damping_limit``: a smaller value raises the stable step (one
#: critically damped bond between free spheres is stable for Δt² k/m* ≤ 4 − 4 a_lim) and adds
#: more inertia Δt θ D in accelerating motion. At 0.1 the 12,000-sphere UCS is stable to
#: ~1.1 × min √(m*/k_n) instead of ~0.87, with the same mean peak, but the 1,000-sphere
#: triaxial's lateral stress strays 2.5% from p in the cracking bursts (1.8% at 0.5; issue 17
#: asks 2%), so the default stays (benchmarks/RESULTS.md, "The explicit damping limit")
A_LIM = 0.5


@njit(cache=True, inline="always")
def _solve_sym(a, dxx, dyy, dzz, dxy, dyz, dxz, bx, by, bz):
    """Solve (a I + D) y = b for symmetric D (stored xx, yy, zz, xy, yz, xz) by cofactors."""
    m00 = a + dxx
    m11 = a + dyy
    m22 = a + dzz
    c00 = m11 * m22 - dyz * dyz
    c01 = dxz * dyz - dxy * m22
    c02 = dxy * dyz - m11 * dxz
    c11 = m00 * m22 - dxz * dxz
    c12 = dxy * dxz - m00 * dyz
    c22 = m00 * m11 - dxy * dxy
    det = m00 * c00 + dxy * c01 + dxz * c02
    inv = 1.0 / det
    return ((c00 * bx + c01 * by + c02 * bz) * inv,
            (c01 * bx + c11 * by + c12 * bz) * inv,
            (c02 * bx + c12 * by + c22 * bz) * inv)


@njit(cache=True, inline="always")
def _implicit_fraction(mass, dt, dxx, dyy, dzz, dxy, dyz, dxz, a_lim):
    """θ = max(0, 1 − a_lim m / (Δt g)), g = Gershgorin bound of the damping matrix."""
    g = max(abs(dxx) + abs(dxy) + abs(dxz), abs(dyy) + abs(dxy) + abs(dyz),
            abs(dzz) + abs(dxz) + abs(dyz))
    if dt * g <= a_lim * mass:
        return 0.0
    return 1.0 - a_lim * mass / (dt * g)


@njit(cache=True, inline="always")
def _trapezoid_work(last, i, g, vx, vy, vz, wx, wy, wz, dt):
    """½Δt (g_last + g)·(v, ω) [J]: the work over the step of a force/torque g (6-tuple: force
    [N], torque [N m]) whose last value is row i of ``last``; then row i becomes g."""
    work = 0.5 * dt * ((last[i, 0] + g[0]) * vx + (last[i, 1] + g[1]) * vy
                       + (last[i, 2] + g[2]) * vz + (last[i, 3] + g[3]) * wx
                       + (last[i, 4] + g[4]) * wy + (last[i, 5] + g[5]) * wz)
    for c in range(6):
        last[i, c] = g[c]
    return work


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def symplectic_euler(P, dt, alpha, gravity, a_lim):
    """Advance P's velocities, spins and positions by one step dt [s] (module docstring); α:
    local damping, gravity: body acceleration [m/s²], [3], a_lim: the largest damping number kept
    explicit (:data:`A_LIM`, ``solver.explicit_damping_limit``).

    P.f_ext is added to the force; a particle with P.fixed = 1 moves at P.v_fixed without spin.

    Energy (nldem.energy): the work of the forces this kernel adds — local damping, the
    implicit part of the damping (the applied force m a minus the explicit total), gravity, f_ext
    and the force that holds a fixed particle on its track (in P.f_imp for those) —
    over the step's displacement v Δt, trapezoidal with the last step's (P.f_loc, P.f_imp),
    into P.d_local, P.d_viscous, P.w_body; and P.ke = ½ m v·v⁺ + ½ I ω·ω⁺ (the kinetic energy
    the leapfrog reading of this scheme conserves with the trapezoidal works)."""
    x = P.x
    v = P.v
    w = P.w
    f = P.f
    t = P.t
    m = P.m
    inertia = P.inertia
    dmat = P.dmat
    rmat = P.rmat
    ke = P.ke
    d_local = P.d_local
    d_viscous = P.d_viscous
    w_body = P.w_body
    f_loc = P.f_loc
    f_imp = P.f_imp
    f_ext = P.f_ext
    f_ext_last = P.f_ext_last
    fixed = P.fixed
    v_fixed = P.v_fixed
    n = x.shape[0]
    for i in prange(n):
        # external force (a pressure on the skin): its work over the step, trapezoidal
        w_body[i] += 0.5 * dt * ((f_ext_last[i, 0] + f_ext[i, 0]) * v[i, 0]
                                 + (f_ext_last[i, 1] + f_ext[i, 1]) * v[i, 1]
                                 + (f_ext_last[i, 2] + f_ext[i, 2]) * v[i, 2])
        for c in range(3):
            f_ext_last[i, c] = f_ext[i, c]
        fx = f[i, 0] + m[i] * gravity[0] + f_ext[i, 0]
        fy = f[i, 1] + m[i] * gravity[1] + f_ext[i, 1]
        fz = f[i, 2] + m[i] * gravity[2] + f_ext[i, 2]
        tx = t[i, 0]
        ty = t[i, 1]
        tz = t[i, 2]
        if fixed[i] != 0:
            # clamped: it moves at v_fixed without spin; the force holding it there is
            # −(the force on it) + m (its acceleration), external, its work trapezoidal
            vx, vy, vz, wx, wy, wz = v[i, 0], v[i, 1], v[i, 2], w[i, 0], w[i, 1], w[i, 2]
            hx = m[i] * (v_fixed[i, 0] - vx) / dt - fx
            hy = m[i] * (v_fixed[i, 1] - vy) / dt - fy
            hz = m[i] * (v_fixed[i, 2] - vz) / dt - fz
            gx, gy, gz = -inertia[i] * wx / dt - tx, -inertia[i] * wy / dt - ty, -inertia[i] * wz / dt - tz
            w_body[i] += _trapezoid_work(f_imp, i, (hx, hy, hz, gx, gy, gz), vx, vy, vz, wx, wy,
                                         wz, dt)
            w_body[i] += m[i] * (gravity[0] * vx + gravity[1] * vy + gravity[2] * vz) * dt
            for c in range(6):
                f_loc[i, c] = 0.0
            for c in range(3):
                v[i, c] = v_fixed[i, c]
                w[i, c] = 0.0
                x[i, c] += v[i, c] * dt
            ke[i] = 0.5 * m[i] * (vx * v[i, 0] + vy * v[i, 1] + vz * v[i, 2])
            continue
        f0x, f0y, f0z, t0x, t0y, t0z = fx, fy, fz, tx, ty, tz
        if alpha != 0.0:
            fx -= alpha * abs(fx) * math.copysign(1.0, v[i, 0]) if v[i, 0] != 0.0 else 0.0
            fy -= alpha * abs(fy) * math.copysign(1.0, v[i, 1]) if v[i, 1] != 0.0 else 0.0
            fz -= alpha * abs(fz) * math.copysign(1.0, v[i, 2]) if v[i, 2] != 0.0 else 0.0
            tx -= alpha * abs(tx) * math.copysign(1.0, w[i, 0]) if w[i, 0] != 0.0 else 0.0
            ty -= alpha * abs(ty) * math.copysign(1.0, w[i, 1]) if w[i, 1] != 0.0 else 0.0
            tz -= alpha * abs(tz) * math.copysign(1.0, w[i, 2]) if w[i, 2] != 0.0 else 0.0
        th = dt * _implicit_fraction(m[i], dt, dmat[i, 0], dmat[i, 1], dmat[i, 2],
                                     dmat[i, 3], dmat[i, 4], dmat[i, 5], a_lim)
        ax, ay, az = _solve_sym(m[i], th * dmat[i, 0], th * dmat[i, 1], th * dmat[i, 2],
                                th * dmat[i, 3], th * dmat[i, 4], th * dmat[i, 5], fx, fy, fz)
        tr = dt * _implicit_fraction(inertia[i], dt, rmat[i, 0], rmat[i, 1], rmat[i, 2],
                                     rmat[i, 3], rmat[i, 4], rmat[i, 5], a_lim)
        bx, by, bz = _solve_sym(inertia[i], tr * rmat[i, 0], tr * rmat[i, 1], tr * rmat[i, 2],
                                tr * rmat[i, 3], tr * rmat[i, 4], tr * rmat[i, 5], tx, ty, tz)
        # energy of the forces added here, over this step's displacement v Δt
        vx, vy, vz, wx, wy, wz = v[i, 0], v[i, 1], v[i, 2], w[i, 0], w[i, 1], w[i, 2]
        if alpha != 0.0:  # (without local damping f_loc stays zero)
            d_local[i] -= _trapezoid_work(f_loc, i, (fx - f0x, fy - f0y, fz - f0z, tx - t0x,
                                                     ty - t0y, tz - t0z), vx, vy, vz, wx, wy, wz, dt)
        d_viscous[i] -= _trapezoid_work(f_imp, i, (m[i] * ax - fx, m[i] * ay - fy, m[i] * az - fz,
                                                   inertia[i] * bx - tx, inertia[i] * by - ty,
                                                   inertia[i] * bz - tz), vx, vy, vz, wx, wy, wz, dt)
        w_body[i] += m[i] * (gravity[0] * vx + gravity[1] * vy + gravity[2] * vz) * dt
        v[i, 0] += ax * dt
        v[i, 1] += ay * dt
        v[i, 2] += az * dt
        w[i, 0] += bx * dt
        w[i, 1] += by * dt
        w[i, 2] += bz * dt
        ke[i] = 0.5 * (m[i] * (vx * v[i, 0] + vy * v[i, 1] + vz * v[i, 2])
                       + inertia[i] * (wx * w[i, 0] + wy * w[i, 1] + wz * w[i, 2]))
        x[i, 0] += v[i, 0] * dt
        x[i, 1] += v[i, 1] * dt
        x[i, 2] += v[i, 2] * dt


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def kinetic_energy(v, w, m, inertia):
    """½ Σ (m v² + I ω²) [J]."""
    e = 0.0
    for i in prange(v.shape[0]):
        e += 0.5 * (m[i] * (v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2)
                    + inertia[i] * (w[i, 0] ** 2 + w[i, 1] ** 2 + w[i, 2] ** 2))
    return e
