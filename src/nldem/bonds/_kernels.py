"""Numba kernel of the non-local bond law (DESIGN §1.3–1.8, §1.10 for broken bonds).

Per bond b between particles i and j (normal n from j to i, δ = d0 − d, A the bond area, σ_b the
averaged tensor of the last step, σ_b = ½(σ_i + σ_j), seed Eq. 5):

* normal force on i along n (compression positive), seed Eqs. 2–3:
  F_n = k_n δ − ν A (σ'_t1t1 + σ'_t2t2),  with σ'_t1t1 + σ'_t2t2 = tr σ_b − n·σ_b·n;
* tangential spring, incremental: F_t ← rotate(F_t) − k_t Δu_t, Δu_t the tangential relative
  displacement of the contact point (the mid-gap point) over the step, rotations included;
* extra shear force, seed Eq. 6: F_x = T − rotate(F_t,old), with T = −A (σ_b n)_t the tangential
  traction of σ_b on i's face (outward normal −n); |F_x| is clipped to |T| (on the vector's
  magnitude, so that the clip does not depend on the choice of t1, t2);
* bending and torsion moments, incremental: M ← rotate(M) − c_M (k_b Δθ_bend + k_tw Δθ_twist),
  k_b = E I / d0, k_tw = G J / d0, Δθ = (ω_i − ω_j) Δt;
* viscous damping c_n = 2γ√(m* k_n) on the normal relative velocity and c_t = 2γ√((2/7)·m* k_t)
  on the tangential one (2/7·m* is the effective mass of a sphere's contact point in tangential
  motion, rotation included: m/(1 + mR²/I) with I = 0.4 m R²); both are constant per bond and
  precomputed once by :func:`damping_coefficients`.

A broken bond is a frictional contact (DESIGN §1.10): F_n = k_n δ in compression (δ > 0), zero
otherwise; |F_t| ≤ μ F_n, no moments, no extra shear force. With the law switch BROKEN_POISSON the
Poisson term stays on in compression (F_n = max(0, k_n δ − ν A (σ'_t1t1 + σ'_t2t2))), the choice
of the first version of nldem.

The kernel writes per bond the elastic force on i (used by the stress tensor), the damping force
on i and its coefficients (c_n, c_t) — the integrator treats the damping semi-implicitly — and
the torques on i and on j; the particle loop in ``nldem.assembly`` gathers them.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .._pair import carry, contact_velocity, lever_torques, pair_normal, pair_spin
from .._vec import FASTMATH, dot
from ..material import BROKEN_POISSON, MOMENTS_ON, MU, NU, POISSON_ON, SHEAR_ON, SHEAR_TORQUE


def damping_coefficients(m, bi, bj, kn, kt, gamma):
    """[nb, 2] viscous coefficients [N s/m] per bond: c_n = 2γ√(m* k_n), c_t = 2γ√((2/7) m* k_t),
    m* = m_i m_j / (m_i + m_j)."""
    m = np.asarray(m, dtype=np.float64)
    mstar = m[bi] * m[bj] / (m[bi] + m[bj])
    out = np.empty((len(bi), 2))
    out[:, 0] = 2.0 * gamma * np.sqrt(mstar * kn)
    out[:, 1] = 2.0 * gamma * np.sqrt(2.0 / 7.0 * mstar * kt)
    return out


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def bond_forces(x, v, w, r, cbond, sigma, bi, bj, d0, area, kn, kt, kb, ktw, intact,
                normal, ft, fx, moment, force, fdamp, cdamp, torque_i, torque_j, branch,
                dist, law, dt):
    """Evaluate every bond once (prange over bonds; each iteration writes only bond b's slots)."""
    nu = law[NU]
    poisson = law[POISSON_ON]
    shear = law[SHEAR_ON]
    shear_torque = law[SHEAR_TORQUE]
    cmom = law[MOMENTS_ON]
    mu = law[MU]
    broken_poisson = law[BROKEN_POISSON]
    nb = bi.shape[0]
    for b in prange(nb):
        i = bi[b]
        j = bj[b]
        d, nx, ny, nz = pair_normal(x, i, j)
        # carry the histories into the new frame: minimal rotation of the normal, then the mean
        # spin of the pair about the normal
        ox = normal[b, 0]
        oy = normal[b, 1]
        oz = normal[b, 2]
        cs, sn = pair_spin(w, i, j, nx, ny, nz, dt)
        tx, ty, tz = carry(ft[b, 0], ft[b, 1], ft[b, 2], ox, oy, oz, nx, ny, nz, cs, sn)
        tn = dot(tx, ty, tz, nx, ny, nz)
        tx -= tn * nx
        ty -= tn * ny
        tz -= tn * nz
        mx, my, mz = carry(moment[b, 0], moment[b, 1], moment[b, 2], ox, oy, oz, nx, ny, nz, cs, sn)
        normal[b, 0] = nx
        normal[b, 1] = ny
        normal[b, 2] = nz
        # branch lengths: centre to the mid-gap point
        ai = 0.5 * (d + r[i] - r[j])
        aj = d - ai
        branch[b] = ai
        dist[b] = d
        dvn, dvtx, dvty, dvtz = contact_velocity(v, w, i, j, nx, ny, nz, ai, aj)
        delta = d0[b] - d
        a = area[b]
        # bond tensor (seed Eq. 5) and its traction on the plane of normal n
        s00 = 0.5 * (sigma[i, 0, 0] + sigma[j, 0, 0])
        s11 = 0.5 * (sigma[i, 1, 1] + sigma[j, 1, 1])
        s22 = 0.5 * (sigma[i, 2, 2] + sigma[j, 2, 2])
        s01 = 0.5 * (sigma[i, 0, 1] + sigma[j, 0, 1])
        s12 = 0.5 * (sigma[i, 1, 2] + sigma[j, 1, 2])
        s02 = 0.5 * (sigma[i, 0, 2] + sigma[j, 0, 2])
        trx = s00 * nx + s01 * ny + s02 * nz
        try_ = s01 * nx + s11 * ny + s12 * nz
        trz = s02 * nx + s12 * ny + s22 * nz
        snn = dot(trx, try_, trz, nx, ny, nz)
        lateral = s00 + s11 + s22 - snn  # σ'_t1t1 + σ'_t2t2
        cn = cbond[b, 0]
        ct = cbond[b, 1]
        fxx = 0.0
        fxy = 0.0
        fxz = 0.0
        damp = 1.0
        if intact[b] == 1:
            fn = kn[b] * delta - poisson * nu * a * (lateral)
            tx -= kt[b] * dvtx * dt
            ty -= kt[b] * dvty * dt
            tz -= kt[b] * dvtz * dt
            if shear != 0.0:
                # target tangential force: traction of σ_b on i's face, outward normal −n
                gx = -a * (trx - snn * nx)
                gy = -a * (try_ - snn * ny)
                gz = -a * (trz - snn * nz)
                # old spring force (rotated, before this step's increment)
                px = gx - (tx + kt[b] * dvtx * dt)
                py = gy - (ty + kt[b] * dvty * dt)
                pz = gz - (tz + kt[b] * dvtz * dt)
                pmag2 = px * px + py * py + pz * pz
                gmag2 = gx * gx + gy * gy + gz * gz
                if pmag2 > gmag2:
                    sc = math.sqrt(gmag2 / pmag2)
                    px *= sc
                    py *= sc
                    pz *= sc
                fxx = px
                fxy = py
                fxz = pz
            if cmom != 0.0:
                dthx = (w[i, 0] - w[j, 0]) * dt
                dthy = (w[i, 1] - w[j, 1]) * dt
                dthz = (w[i, 2] - w[j, 2]) * dt
                twist = dot(dthx, dthy, dthz, nx, ny, nz)
                bx = dthx - twist * nx
                by = dthy - twist * ny
                bz = dthz - twist * nz
                mx -= cmom * (kb[b] * bx + ktw[b] * twist * nx)
                my -= cmom * (kb[b] * by + ktw[b] * twist * ny)
                mz -= cmom * (kb[b] * bz + ktw[b] * twist * nz)
            else:
                mx = 0.0
                my = 0.0
                mz = 0.0
        else:
            mx = 0.0
            my = 0.0
            mz = 0.0
            if delta > 0.0:
                fn = kn[b] * delta - broken_poisson * poisson * nu * a * lateral
                if fn < 0.0:
                    fn = 0.0
                tx -= kt[b] * dvtx * dt
                ty -= kt[b] * dvty * dt
                tz -= kt[b] * dvtz * dt
                tmag2 = tx * tx + ty * ty + tz * tz
                tmax = mu * fn
                if tmag2 > tmax * tmax:
                    sc = tmax / math.sqrt(tmag2)
                    tx *= sc
                    ty *= sc
                    tz *= sc
                    ct = 0.0  # sliding: friction is the dissipation
            else:
                fn = 0.0
                tx = 0.0
                ty = 0.0
                tz = 0.0
                damp = 0.0
        ft[b, 0] = tx
        ft[b, 1] = ty
        ft[b, 2] = tz
        fx[b, 0] = fxx
        fx[b, 1] = fxy
        fx[b, 2] = fxz
        moment[b, 0] = mx
        moment[b, 1] = my
        moment[b, 2] = mz
        force[b, 0] = fn * nx + tx + fxx
        force[b, 1] = fn * ny + ty + fxy
        force[b, 2] = fn * nz + tz + fxz
        fdnx = -damp * cn * dvn * nx
        fdny = -damp * cn * dvn * ny
        fdnz = -damp * cn * dvn * nz
        fdtx = -damp * ct * dvtx
        fdty = -damp * ct * dvty
        fdtz = -damp * ct * dvtz
        cdamp[b, 0] = damp * cn
        cdamp[b, 1] = damp * ct
        fdamp[b, 0] = fdnx + fdtx
        fdamp[b, 1] = fdny + fdty
        fdamp[b, 2] = fdnz + fdtz
        # tangential force acting at the contact point (the couple of F_x only if asked for)
        qx = tx + fdtx + shear_torque * fxx
        qy = ty + fdty + shear_torque * fxy
        qz = tz + fdtz + shear_torque * fxz
        c1x, c1y, c1z, c2x, c2y, c2z = lever_torques(nx, ny, nz, ai, aj, qx, qy, qz)
        torque_i[b, 0] = c1x + mx
        torque_i[b, 1] = c1y + my
        torque_i[b, 2] = c1z + mz
        torque_j[b, 0] = c2x - mx
        torque_j[b, 1] = c2y - my
        torque_j[b, 2] = c2z - mz
