"""Numba kernel of the discontinuum contact law for unbonded sphere pairs (DESIGN §1.10).

Per candidate pair c = (i, j) from the Verlet list (normal n from j to i, overlap
δ = R_i + R_j − d > 0 in contact):

* linear: F_n = k_n δ with k_n = E π R̄/2, R̄ = (R_i + R_j)/2 (the bond stiffness E A⁰/d of a
  touching pair), k_t = k_n G/E;
* Hertz–Mindlin: F_n = (4/3) E* √R* δ^{3/2}, k_t = 8 G* √(R* δ), with R* = R_i R_j/(R_i + R_j),
  E* = E / (2(1 − ν²)), G* = G / (2(2 − ν)) (identical materials);
* tangential spring, incremental (history rotated into the new contact plane), capped by
  Coulomb friction |F_t| ≤ μ F_n; viscous damping 2γ√(m* k) (tangential: (2/7)·m*).
Out of contact every output and the history are zero. Outputs as the bond kernel: elastic force
on i, damping force on i, torques on i and j, normal, branch length a_i and distance.
"""
from __future__ import annotations

import math

from numba import njit, prange

from .._pair import carry, contact_velocity, lever_torques, pair_normal, pair_spin
from .._vec import FASTMATH, dot
from ..material import GAMMA, HERTZ, MU, NU, SHEAR_MOD, YOUNG


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def contact_forces(x, v, w, r, m, ci, cj, ft, normal, force, fdamp, cdamp, torque_i, torque_j,
                   branch, dist, law, dt):
    young = law[YOUNG]
    gmod = law[SHEAR_MOD]
    nu = law[NU]
    mu = law[MU]
    gamma = law[GAMMA]
    hertz = law[HERTZ]
    nc = ci.shape[0]
    for c in prange(nc):
        i = ci[c]
        j = cj[c]
        d, nx, ny, nz = pair_normal(x, i, j)
        ov = r[i] + r[j] - d
        ai = r[i] - 0.5 * ov
        branch[c] = ai
        dist[c] = d
        if ov <= 0.0:
            cdamp[c, 0] = 0.0
            cdamp[c, 1] = 0.0
            for k in range(3):
                ft[c, k] = 0.0
                force[c, k] = 0.0
                fdamp[c, k] = 0.0
                torque_i[c, k] = 0.0
                torque_j[c, k] = 0.0
            normal[c, 0] = nx
            normal[c, 1] = ny
            normal[c, 2] = nz
            continue
        aj = d - ai
        tx, ty, tz = ft[c, 0], ft[c, 1], ft[c, 2]
        if tx != 0.0 or ty != 0.0 or tz != 0.0:
            cs, sn = pair_spin(w, i, j, nx, ny, nz, dt)
            tx, ty, tz = carry(tx, ty, tz, normal[c, 0], normal[c, 1], normal[c, 2], nx, ny, nz, cs, sn)
            tn = dot(tx, ty, tz, nx, ny, nz)
            tx -= tn * nx
            ty -= tn * ny
            tz -= tn * nz
        normal[c, 0] = nx
        normal[c, 1] = ny
        normal[c, 2] = nz
        dvn, dvtx, dvty, dvtz = contact_velocity(v, w, i, j, nx, ny, nz, ai, aj)
        if hertz != 0.0:
            rstar = r[i] * r[j] / (r[i] + r[j])
            estar = young / (2.0 * (1.0 - nu * nu))
            gstar = gmod / (2.0 * (2.0 - nu))
            kn = 2.0 * estar * math.sqrt(rstar * ov)
            fn = 4.0 / 3.0 * estar * math.sqrt(rstar) * ov**1.5
            kt = 8.0 * gstar * math.sqrt(rstar * ov)
        else:
            kn = young * math.pi * 0.25 * (r[i] + r[j])
            fn = kn * ov
            kt = kn * gmod / young
        mstar = m[i] * m[j] / (m[i] + m[j])
        cn = 2.0 * gamma * math.sqrt(mstar * kn)
        ct = 2.0 * gamma * math.sqrt(2.0 / 7.0 * mstar * kt)
        tx -= kt * dvtx * dt
        ty -= kt * dvty * dt
        tz -= kt * dvtz * dt
        tmag = math.sqrt(tx * tx + ty * ty + tz * tz)
        tmax = mu * fn
        if tmag > tmax:
            sc = tmax / tmag
            tx *= sc
            ty *= sc
            tz *= sc
            ct = 0.0
        ft[c, 0] = tx
        ft[c, 1] = ty
        ft[c, 2] = tz
        force[c, 0] = fn * nx + tx
        force[c, 1] = fn * ny + ty
        force[c, 2] = fn * nz + tz
        fdn = -cn * dvn
        # no clamp: the linear dashpot's e(γ) relation (e = 0 ⇒ γ = 1) assumes none;
        # clamping the pull would let a critically damped sphere leave at ~e⁻² of its speed
        cdamp[c, 0] = cn
        cdamp[c, 1] = ct
        fdamp[c, 0] = fdn * nx - ct * dvtx
        fdamp[c, 1] = fdn * ny - ct * dvty
        fdamp[c, 2] = fdn * nz - ct * dvtz
        qx = tx - ct * dvtx
        qy = ty - ct * dvty
        qz = tz - ct * dvtz
        c1x, c1y, c1z, c2x, c2y, c2z = lever_torques(nx, ny, nz, ai, aj, qx, qy, qz)
        torque_i[c, 0] = c1x
        torque_i[c, 1] = c1y
        torque_i[c, 2] = c1z
        torque_j[c, 0] = c2x
        torque_j[c, 1] = c2y
        torque_j[c, 2] = c2z


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def max_displacement_sq(x, xref):
    """max_i |x_i − xref_i|² (for the Verlet rebuild test)."""
    n = x.shape[0]
    best = 0.0
    for i in prange(n):
        d = (x[i, 0] - xref[i, 0]) ** 2 + (x[i, 1] - xref[i, 1]) ** 2 + (x[i, 2] - xref[i, 2]) ** 2
        best = max(best, d)
    return best
