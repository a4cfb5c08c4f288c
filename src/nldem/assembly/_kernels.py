"""Per-particle gather and the averaged particle stress tensor (DESIGN §1.4, seed Eq. 1).

Interactions (bonds, unbonded contacts) store the elastic force on their first particle i, the
damping force on i, and the torques on i and j. Each particle p sums its interactions through a
CSR incidence list (``ptr``, ``ent``): one ``prange`` iteration per particle writes only row p,
so there are no races and the summation order is fixed (deterministic results).

Stress: σ_p = (1/V_p) Σ_c F_c ⊗ l_c with F_c the elastic force on p at contact c and
l_c the vector from p's centre to the mid-gap point. For p = i, F = F_b and l = −n a_i; for p = j,
F = −F_b and l = +n a_j; both give −a_p F_b ⊗ n.
"""
from __future__ import annotations

from numba import njit, prange

from .._vec import FASTMATH


@njit(cache=True, inline="always")
def add_damping(dmat, rmat, p, cn, ct, nx, ny, nz, a):
    """Add one contact's damping matrices to particle p: c_t I + (c_n − c_t) n⊗n (translation)
    and c_t a² (I − n⊗n) (rotation, lever a), stored as (xx, yy, zz, xy, yz, xz)."""
    dc = cn - ct
    rc = ct * a * a
    dmat[p, 0] += ct + dc * nx * nx
    dmat[p, 1] += ct + dc * ny * ny
    dmat[p, 2] += ct + dc * nz * nz
    dmat[p, 3] += dc * nx * ny
    dmat[p, 4] += dc * ny * nz
    dmat[p, 5] += dc * nx * nz
    rmat[p, 0] += rc * (1.0 - nx * nx)
    rmat[p, 1] += rc * (1.0 - ny * ny)
    rmat[p, 2] += rc * (1.0 - nz * nz)
    rmat[p, 3] -= rc * nx * ny
    rmat[p, 4] -= rc * ny * nz
    rmat[p, 5] -= rc * nx * nz


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def gather(ptr, ent, bi, force, fdamp, cdamp, torque_i, torque_j, normal, branch, dist,
           f, t, sraw, dmat, rmat, init):
    """Add interaction forces, torques and stress moments into rows of f, t, sraw, and the
    damping matrices into dmat / rmat (zeroing them first when ``init``).

    dmat[p] = Σ c_t I + (c_n − c_t) n⊗n (translational damping of p by its contacts) and
    rmat[p] = Σ c_t a_p² (I − n⊗n) (rotational), stored as (xx, yy, zz, xy, yz, xz): the
    integrator uses them to treat the damping force implicitly in p's own velocity.
    """
    n = ptr.shape[0] - 1
    for p in prange(n):
        if init:
            for c in range(3):
                f[p, c] = 0.0
                t[p, c] = 0.0
                for e in range(3):
                    sraw[p, c, e] = 0.0
            for c in range(6):
                dmat[p, c] = 0.0
                rmat[p, c] = 0.0
        for k in range(ptr[p], ptr[p + 1]):
            b = ent[k]
            if bi[b] == p:
                a = branch[b]
                for c in range(3):
                    f[p, c] += force[b, c] + fdamp[b, c]
                    t[p, c] += torque_i[b, c]
            else:
                a = dist[b] - branch[b]
                for c in range(3):
                    f[p, c] -= force[b, c] + fdamp[b, c]
                    t[p, c] += torque_j[b, c]
            for c in range(3):
                for e in range(3):
                    sraw[p, c, e] -= a * force[b, c] * normal[b, e]
            cn = cdamp[b, 0]
            ct = cdamp[b, 1]
            if cn != 0.0 or ct != 0.0:
                add_damping(dmat, rmat, p, cn, ct, normal[b, 0], normal[b, 1], normal[b, 2], a)


@njit(parallel=True, cache=True, fastmath=FASTMATH)
def finish_stress(sraw, volume, src, sigma, max_magnitude):
    """σ_p = sym(sraw[s] / V_s) with s = src[p] (skin particles take an interior tensor).

    Symmetrisation: plain average ½(S + Sᵀ), or (``max_magnitude``) the off-diagonal entry of
    larger magnitude of each pair, as the reference implementation does.
    """
    n = sraw.shape[0]
    for p in prange(n):
        s = src[p]
        iv = 1.0 / volume[s]
        for c in range(3):
            sigma[p, c, c] = sraw[s, c, c] * iv
            for e in range(c + 1, 3):
                u = sraw[s, c, e]
                l = sraw[s, e, c]
                if max_magnitude:
                    val = u if abs(u) >= abs(l) else l
                else:
                    val = 0.5 * (u + l)
                sigma[p, c, e] = val * iv
                sigma[p, e, c] = val * iv
