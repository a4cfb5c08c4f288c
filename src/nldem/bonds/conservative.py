"""The conservative formulation of the non-local terms (``bonds.formulation = "conservative"``;
DESIGN §6.6, issue 21 item 3).

The paper's Poisson and shear terms (seed Eqs. 2–6) are forces computed from the neighbours'
stress tensors of the previous step: they derive from no potential, and the undamped system
gains energy (flutter, :mod:`nldem.stability`). This formulation replaces both by an energy:

    U = U_local + Σ_i V_i W(E_i),   W(E) = ½ λ' (tr E)² + μ' E:E,

U_local the bond springs and moments of the local law (the two paper terms off), V_i the
particle's representative volume, and E_i = ½(F_iᵀF_i − I) the Green–Lagrange strain of the
least-squares deformation gradient of the particle's intact bonded neighbourhood, in the
reference configuration:

    F_i = I + H_i,   H_i = Σ_j (u_j − u_i) ⊗ b_ij,   b_ij = G_i⁻¹ Δx⁰_ij,
    G_i = Σ_j Δx⁰_ij ⊗ Δx⁰_ij,   Δx⁰_ij = x⁰_j − x⁰_i,

(exact for an affine displacement field; unit weights). Since F_i is linear in the positions,
−∂U/∂x is a sum over bonds: with Q_i = V_i F_i S_i G_i⁻¹ (S_i = ∂W/∂E, the correction stress),
bond (i, j) adds (Q_i + Q_j) Δx⁰_ij to the force on i and the opposite to j, at the centres (the
energy does not depend on the spins, so no torque). Two passes per step:
:func:`correction_strain` (particles, from the current positions) and the bond kernel
(:func:`nldem.bonds._kernels.bond_forces`). Nothing is lagged, so the stiffness is symmetric and
the leapfrog conserves a shadow energy. E_i is frame-indifferent (a rigid rotation of any size
leaves it zero).

A particle with fewer than :data:`MIN_BONDS` intact bonds, or an ill-conditioned G_i
(det G_i < :data:`MIN_CONDITION` (tr G_i / 3)³), has no correction (``P.cons_ok = 0``): the
summary counts them. Bond damage (softening) does not scale the correction.

(λ', μ') make the homogeneous response the isotropic continuum with the input E and ν: they
are the target Lamé constants minus those of the local network, from the bond fabric
(:func:`network_moduli`: the affine, Voigt, estimate, isotropic part) — no calibration.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .._vec import FASTMATH
from ..material import CONS_LAMBDA, CONS_MU

#: fewest intact bonds a particle needs for its strain fit (3 fit F exactly, with no check)
MIN_BONDS = 4
#: smallest det G / (tr G / 3)³ of a well-posed fit (1 for an isotropic neighbourhood, 0 for a
#: planar one)
MIN_CONDITION = 1e-3


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def correction_strain(P, B, law):
    """Pass 1 of the conservative formulation (module docstring): for every particle, from the
    current positions and its intact bonds, write P.cons_q (Q_i), P.cons_s (S_i), P.cons_u
    (V_i W(E_i)) and P.cons_ok. A prange over particles; each iteration writes row p only."""
    x = P.x
    x0 = P.x0
    vol = P.volume
    cq = P.cons_q
    cs = P.cons_s
    cu = P.cons_u
    cok = P.cons_ok
    ptr = B.ptr
    ent = B.ent
    bi = B.i
    bj = B.j
    intact = B.intact
    lam = law[CONS_LAMBDA]
    mu = law[CONS_MU]
    n = x.shape[0]
    for p in prange(n):
        # G = Σ r0 ⊗ r0 and D = Σ du ⊗ r0 (du = r − r0 the relative displacement)
        g00 = 0.0
        g11 = 0.0
        g22 = 0.0
        g01 = 0.0
        g12 = 0.0
        g02 = 0.0
        d00 = 0.0
        d01 = 0.0
        d02 = 0.0
        d10 = 0.0
        d11 = 0.0
        d12 = 0.0
        d20 = 0.0
        d21 = 0.0
        d22 = 0.0
        cnt = 0
        for k in range(ptr[p], ptr[p + 1]):
            b = ent[k]
            if intact[b] == 0:
                continue
            o = bj[b] if bi[b] == p else bi[b]
            rx = x0[o, 0] - x0[p, 0]
            ry = x0[o, 1] - x0[p, 1]
            rz = x0[o, 2] - x0[p, 2]
            ux = (x[o, 0] - x[p, 0]) - rx
            uy = (x[o, 1] - x[p, 1]) - ry
            uz = (x[o, 2] - x[p, 2]) - rz
            g00 += rx * rx
            g11 += ry * ry
            g22 += rz * rz
            g01 += rx * ry
            g12 += ry * rz
            g02 += rx * rz
            d00 += ux * rx
            d01 += ux * ry
            d02 += ux * rz
            d10 += uy * rx
            d11 += uy * ry
            d12 += uy * rz
            d20 += uz * rx
            d21 += uz * ry
            d22 += uz * rz
            cnt += 1
        # G⁻¹ by cofactors (G symmetric)
        c00 = g11 * g22 - g12 * g12
        c01 = g02 * g12 - g01 * g22
        c02 = g01 * g12 - g11 * g02
        c11 = g00 * g22 - g02 * g02
        c12 = g01 * g02 - g00 * g12
        c22 = g00 * g11 - g01 * g01
        det = g00 * c00 + g01 * c01 + g02 * c02
        tr3 = (g00 + g11 + g22) / 3.0
        if cnt < MIN_BONDS or det <= MIN_CONDITION * tr3 * tr3 * tr3:
            for a in range(3):
                for c in range(3):
                    cq[p, a, c] = 0.0
                    cs[p, a, c] = 0.0
            cu[p] = 0.0
            cok[p] = 0
            continue
        inv = 1.0 / det
        i00 = c00 * inv
        i01 = c01 * inv
        i02 = c02 * inv
        i11 = c11 * inv
        i12 = c12 * inv
        i22 = c22 * inv
        # displacement gradient H = D G⁻¹
        h00 = d00 * i00 + d01 * i01 + d02 * i02
        h01 = d00 * i01 + d01 * i11 + d02 * i12
        h02 = d00 * i02 + d01 * i12 + d02 * i22
        h10 = d10 * i00 + d11 * i01 + d12 * i02
        h11 = d10 * i01 + d11 * i11 + d12 * i12
        h12 = d10 * i02 + d11 * i12 + d12 * i22
        h20 = d20 * i00 + d21 * i01 + d22 * i02
        h21 = d20 * i01 + d21 * i11 + d22 * i12
        h22 = d20 * i02 + d21 * i12 + d22 * i22
        # Green–Lagrange E = ½(H + Hᵀ + HᵀH)
        e00 = h00 + 0.5 * (h00 * h00 + h10 * h10 + h20 * h20)
        e11 = h11 + 0.5 * (h01 * h01 + h11 * h11 + h21 * h21)
        e22 = h22 + 0.5 * (h02 * h02 + h12 * h12 + h22 * h22)
        e01 = 0.5 * (h01 + h10 + h00 * h01 + h10 * h11 + h20 * h21)
        e12 = 0.5 * (h12 + h21 + h01 * h02 + h11 * h12 + h21 * h22)
        e02 = 0.5 * (h02 + h20 + h00 * h02 + h10 * h12 + h20 * h22)
        tre = e00 + e11 + e22
        ee = (e00 * e00 + e11 * e11 + e22 * e22
              + 2.0 * (e01 * e01 + e12 * e12 + e02 * e02))
        s00 = lam * tre + 2.0 * mu * e00
        s11 = lam * tre + 2.0 * mu * e11
        s22 = lam * tre + 2.0 * mu * e22
        s01 = 2.0 * mu * e01
        s12 = 2.0 * mu * e12
        s02 = 2.0 * mu * e02
        v = vol[p]
        cu[p] = v * (0.5 * lam * tre * tre + mu * ee)
        cok[p] = 1
        cs[p, 0, 0] = s00
        cs[p, 1, 1] = s11
        cs[p, 2, 2] = s22
        cs[p, 0, 1] = s01
        cs[p, 1, 0] = s01
        cs[p, 1, 2] = s12
        cs[p, 2, 1] = s12
        cs[p, 0, 2] = s02
        cs[p, 2, 0] = s02
        # first Piola–Kirchhoff stress P = F S, F = I + H
        p00 = s00 + h00 * s00 + h01 * s01 + h02 * s02
        p01 = s01 + h00 * s01 + h01 * s11 + h02 * s12
        p02 = s02 + h00 * s02 + h01 * s12 + h02 * s22
        p10 = s01 + h10 * s00 + h11 * s01 + h12 * s02
        p11 = s11 + h10 * s01 + h11 * s11 + h12 * s12
        p12 = s12 + h10 * s02 + h11 * s12 + h12 * s22
        p20 = s02 + h20 * s00 + h21 * s01 + h22 * s02
        p21 = s12 + h20 * s01 + h21 * s11 + h22 * s12
        p22 = s22 + h20 * s02 + h21 * s12 + h22 * s22
        # Q = V P G⁻¹
        cq[p, 0, 0] = v * (p00 * i00 + p01 * i01 + p02 * i02)
        cq[p, 0, 1] = v * (p00 * i01 + p01 * i11 + p02 * i12)
        cq[p, 0, 2] = v * (p00 * i02 + p01 * i12 + p02 * i22)
        cq[p, 1, 0] = v * (p10 * i00 + p11 * i01 + p12 * i02)
        cq[p, 1, 1] = v * (p10 * i01 + p11 * i11 + p12 * i12)
        cq[p, 1, 2] = v * (p10 * i02 + p11 * i12 + p12 * i22)
        cq[p, 2, 0] = v * (p20 * i00 + p21 * i01 + p22 * i02)
        cq[p, 2, 1] = v * (p20 * i01 + p21 * i11 + p22 * i12)
        cq[p, 2, 2] = v * (p20 * i02 + p21 * i12 + p22 * i22)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def correction_force(cq, x0, i, j):
    """Force on i [N] of bond (i, j) from the correction energy: (Q_i + Q_j)(x⁰_j − x⁰_i)."""
    rx = x0[j, 0] - x0[i, 0]
    ry = x0[j, 1] - x0[i, 1]
    rz = x0[j, 2] - x0[i, 2]
    return ((cq[i, 0, 0] + cq[j, 0, 0]) * rx + (cq[i, 0, 1] + cq[j, 0, 1]) * ry
            + (cq[i, 0, 2] + cq[j, 0, 2]) * rz,
            (cq[i, 1, 0] + cq[j, 1, 0]) * rx + (cq[i, 1, 1] + cq[j, 1, 1]) * ry
            + (cq[i, 1, 2] + cq[j, 1, 2]) * rz,
            (cq[i, 2, 0] + cq[j, 2, 0]) * rx + (cq[i, 2, 1] + cq[j, 2, 1]) * ry
            + (cq[i, 2, 2] + cq[j, 2, 2]) * rz)


# ---------------------------------------------------------------------- the moduli
def lame(young: float, poisson: float) -> tuple[float, float]:
    """(λ, μ) [Pa] of the isotropic continuum with Young's modulus E and Poisson's ratio ν."""
    lam = young * poisson / ((1.0 + poisson) * (1.0 - 2.0 * poisson))
    return lam, young / (2.0 * (1.0 + poisson))


def network_moduli(volume, d0, kn, kt, intact=None) -> tuple[float, float]:
    """(λ_L, μ_L) [Pa]: the isotropic part of the affine (Voigt) stiffness of the local bond
    springs. A bond of length d, normal n stores ½ k_n d² (n·ε·n)² + ½ k_t d² |(I − n⊗n) ε n|²
    under a uniform strain ε (no particle rotation); the isotropic projection
    (K = C_iijj / 9, μ = (C_ijij − C_iijj / 3) / 10) of Σ_b / V of these tensors depends on the
    bonds only through S_n = Σ k_n d² / V and S_t = Σ k_t d² / V:
    λ_L = (S_n − S_t) / 15, μ_L = S_n / 15 + S_t / 10 (V = Σ V_i)."""
    d0 = np.asarray(d0, dtype=np.float64)
    w = np.ones_like(d0) if intact is None else (np.asarray(intact) == 1).astype(np.float64)
    v = float(np.sum(volume))
    sn = float(np.sum(w * np.asarray(kn) * d0 * d0)) / v
    st = float(np.sum(w * np.asarray(kt) * d0 * d0)) / v
    return (sn - st) / 15.0, sn / 15.0 + st / 10.0


def correction_moduli(young: float, poisson: float, volume, d0, kn, kt) -> tuple[float, float]:
    """(λ', μ') [Pa] of the correction energy: the target Lamé constants of (E, ν) minus the
    local network's (:func:`network_moduli`)."""
    lt, mt = lame(young, poisson)
    ll, ml = network_moduli(volume, d0, kn, kt)
    return lt - ll, mt - ml


def set_correction(sim, young: float, poisson: float) -> tuple[float, float]:
    """Set (λ', μ') of ``sim``'s law table from its bonds (:func:`correction_moduli`); the law
    must be the conservative formulation. Returns them [Pa]."""
    from ..material import CONSERVATIVE

    if sim.law[CONSERVATIVE] == 0.0:
        raise ValueError("set_correction: the law is not the conservative formulation")
    p, b = sim.p, sim.b
    lam, mu = correction_moduli(young, poisson, p.volume, b.d0, b.kn, b.kt)
    sim.law[CONS_LAMBDA] = lam
    sim.law[CONS_MU] = mu
    return lam, mu


def correction_energy(sim) -> float:
    """Σ_i V_i W(E_i) [J] of the current positions (runs pass 1)."""
    correction_strain(sim.p.kernel(), sim.b.kernel(), sim.law)
    return float(np.sum(sim.p.cons_u))
