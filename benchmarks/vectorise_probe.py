"""What stops LLVM from vectorising the bond kernel: a probe on the first half of its arithmetic.

    NUMBA_NUM_THREADS=1 python benchmarks/vectorise_probe.py [BONDS] [PARTICLES]

One prange loop over random bonds (default 60,000 between 12,000 particles) does what the bond
kernel does first: the pair frame, the minimal rotation and spin of the tangential history, the
contact-point velocity, the spring increment and the extra shear force's clip (branch-free).
It is compiled five ways (BUILDS: two loop bodies, :func:`package_loop` and :func:`flat_loop`,
with the vector accessors of each layout):

* ``package helpers, rows``: the helpers as nldem has them (``pair_frame`` and
  ``contact_velocity`` return nested tuples and are not inlined at numba's IR level), vectors as
  rows of [n, 3] arrays: the kernels' layout today;
* ``package helpers, columns``: the same with the vectors as columns of [3, n] arrays;
* ``flat inline helpers, rows``: the helpers returning flat tuples, ``inline="always"`` (the
  ``*_flat`` copies here of ``nldem._pair.pair_frame`` and ``contact_velocity``), rows;
* ``flat inline helpers, columns``: and the vectors as columns of [3, n] arrays;
* ``flat inline, bond columns``: the per-bond vectors as columns, the particles' as rows.

For each: the best time of 5 blocks of 50 calls [ms] and the number of packed (ymm/zmm)
double-precision instructions in the assembly. All agree to rounding (checked).
Session 12 (benchmarks/RESULTS.md): only the last two vectorise. Session 13: the whole bond
kernel built the last way, and split so that its intact-bond loop has no branch
(``benchmarks/experiments/vectorised_bond_loop.diff``), vectorises too, but runs no faster than
the scalar kernel on this host: the probe's gain does not carry over.
"""
from __future__ import annotations

import math
import re
import sys
import time

import numpy as np
from numba import njit, prange

from nldem._pair import contact_velocity, pair_frame, spring_increment, tangential_part
from nldem._vec import FASTMATH, cross, dot, rotate_about_cs, row3, store3


@njit(inline="always")
def col3(a, i):
    return a[0, i], a[1, i], a[2, i]


@njit(inline="always")
def cstore3(a, i, v):
    a[0, i] = v[0]
    a[1, i] = v[1]
    a[2, i] = v[2]


@njit(inline="always", fastmath=FASTMATH)
def spin_cs(a):
    """cos a, sin a by the series of nldem._pair.cos_sin_small (no large-angle branch)."""
    a2 = a * a
    c = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 * (1.0 / 720.0 - a2 / 40320.0)))
    s = a * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 * (1.0 / 5040.0 - a2 / 362880.0))))
    return c, s


@njit(inline="always", fastmath=FASTMATH)
def carry_flat(h, o, n, cs, sn):
    """nldem._pair.carry without the antiparallel branch."""
    kx, ky, kz = cross(o[0], o[1], o[2], n[0], n[1], n[2])
    c = dot(o[0], o[1], o[2], n[0], n[1], n[2])
    cx, cy, cz = cross(kx, ky, kz, h[0], h[1], h[2])
    kv = dot(kx, ky, kz, h[0], h[1], h[2]) / (1.0 + c)
    return rotate_about_cs(h[0] * c + cx + kx * kv, h[1] * c + cy + ky * kv,
                           h[2] * c + cz + kz * kv, n[0], n[1], n[2], cs, sn)


@njit(inline="always", fastmath=FASTMATH)
def clip_flat(g, h):
    """h scaled to |h| ≤ |g| without a branch."""
    g2 = g[0] * g[0] + g[1] * g[1] + g[2] * g[2]
    h2 = h[0] * h[0] + h[1] * h[1] + h[2] * h[2]
    sc = math.sqrt(g2 / max(h2, g2, 1e-300))
    return h[0] * sc, h[1] * sc, h[2] * sc


@njit(inline="always", fastmath=FASTMATH)
def pair_frame_flat(xi, xj):
    dx = xi[0] - xj[0]
    dy = xi[1] - xj[1]
    dz = xi[2] - xj[2]
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    inv = 1.0 / d
    return d, dx * inv, dy * inv, dz * inv


@njit(inline="always", fastmath=FASTMATH)
def contact_velocity_flat(vi, wi, vj, wj, n, ai, aj):
    cix, ciy, ciz = cross(wi[0], wi[1], wi[2], -n[0] * ai, -n[1] * ai, -n[2] * ai)
    cjx, cjy, cjz = cross(wj[0], wj[1], wj[2], n[0] * aj, n[1] * aj, n[2] * aj)
    dvx = vi[0] + cix - vj[0] - cjx
    dvy = vi[1] + ciy - vj[1] - cjy
    dvz = vi[2] + ciz - vj[2] - cjz
    dvn = dot(dvx, dvy, dvz, n[0], n[1], n[2])
    return dvn, dvx - dvn * n[0], dvy - dvn * n[1], dvz - dvn * n[2]


def package_loop(pget, bget, bput):
    """The probe's loop with the package's helpers; pget / bget, bput: how a particle's /
    bond's 3-vector is read and written (row3, store3 for [n, 3]; col3, cstore3 for [3, n])."""
    @njit(parallel=True, fastmath=FASTMATH)
    def loop(bi, bj, x, v, w, r, normal, ft, fx, kt, dt):
        for b in prange(bi.shape[0]):
            i = bi[b]
            j = bj[b]
            d, n = pair_frame(pget(x, i), pget(x, j))
            wi = pget(w, i)
            wj = pget(w, j)
            vi = pget(v, i)
            vj = pget(v, j)
            cs, sn = spin_cs(0.5 * dot(wi[0] + wj[0], wi[1] + wj[1], wi[2] + wj[2],
                                       n[0], n[1], n[2]) * dt)
            t_old = tangential_part(carry_flat(bget(ft, b), bget(normal, b), n, cs, sn), n)
            ai = 0.5 * (d + r[i] - r[j])
            dvn, dvt = contact_velocity(vi, wi, vj, wj, n, ai, d - ai)
            bput(ft, b, spring_increment(t_old, kt[b], dvt, dt))
            bput(fx, b, clip_flat((dvn * n[0], dvn * n[1], dvn * n[2]), t_old))
            bput(normal, b, n)
    return loop


def flat_loop(pget, bget, bput):
    """The same loop with the flat-tuple, IR-inlined helpers."""
    @njit(parallel=True, fastmath=FASTMATH)
    def loop(bi, bj, x, v, w, r, normal, ft, fx, kt, dt):
        for b in prange(bi.shape[0]):
            i = bi[b]
            j = bj[b]
            d, nx, ny, nz = pair_frame_flat(pget(x, i), pget(x, j))
            n = (nx, ny, nz)
            wi = pget(w, i)
            wj = pget(w, j)
            vi = pget(v, i)
            vj = pget(v, j)
            cs, sn = spin_cs(0.5 * dot(wi[0] + wj[0], wi[1] + wj[1], wi[2] + wj[2],
                                       n[0], n[1], n[2]) * dt)
            t_old = tangential_part(carry_flat(bget(ft, b), bget(normal, b), n, cs, sn), n)
            ai = 0.5 * (d + r[i] - r[j])
            dvn, tx, ty, tz = contact_velocity_flat(vi, wi, vj, wj, n, ai, d - ai)
            bput(ft, b, spring_increment(t_old, kt[b], (tx, ty, tz), dt))
            bput(fx, b, clip_flat((dvn * n[0], dvn * n[1], dvn * n[2]), t_old))
            bput(normal, b, n)
    return loop


#: name, loop factory, particle layout, bond layout ("rows" [n, 3] or "columns" [3, n])
BUILDS = (("package helpers, rows", package_loop, "rows", "rows"),
          ("package helpers, columns", package_loop, "columns", "columns"),
          ("flat inline helpers, rows", flat_loop, "rows", "rows"),
          ("flat inline helpers, columns", flat_loop, "columns", "columns"),
          ("flat inline, bond columns", flat_loop, "rows", "columns"))
ACCESS = {"rows": (row3, store3), "columns": (col3, cstore3)}


def main(nb: int = 60000, npt: int = 12000) -> None:
    rng = np.random.default_rng(0)
    bi = rng.integers(0, npt, nb)
    bj = (bi + 1 + rng.integers(0, npt - 1, nb)) % npt  # never i = j
    x = rng.random((npt, 3))
    v = 1e-3 * rng.random((npt, 3))
    w = 1e-2 * rng.random((npt, 3))
    r = 0.01 + 1e-3 * rng.random(npt)
    normal = rng.random((nb, 3))
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    ft = rng.random((nb, 3))
    kt = rng.random(nb)
    out = {}
    for name, factory, players, blayers in BUILDS:
        f = factory(ACCESS[players][0], *ACCESS[blayers])
        tp = (lambda a: np.ascontiguousarray(a.T)) if players == "columns" else np.copy
        t = (lambda a: np.ascontiguousarray(a.T)) if blayers == "columns" else np.copy
        args = (bi, bj, tp(x), tp(v), tp(w), r, t(normal), t(ft), t(np.zeros((nb, 3))), kt, 1e-6)
        one = [a.copy() if isinstance(a, np.ndarray) else a for a in args]
        f(*one)  # compile, and one step from the common start for the comparison
        out[name] = [one[k].T if blayers == "columns" else one[k] for k in (6, 7, 8)]
        best = 1e9
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(50):
                f(*args)
            best = min(best, (time.perf_counter() - t0) / 50)
        asm = "\n".join(f.inspect_asm().values())
        packed = len(re.findall(r"v[a-z0-9]+pd\s+%[yz]mm", asm))
        print(f"{name:30s} {best * 1e3:7.3f} ms   packed instructions {packed}", flush=True)
    ref = out["package helpers, rows"]
    for name, arrs in out.items():
        dev = max(float(np.max(np.abs(a - b))) for a, b in zip(arrs, ref))
        assert dev < 1e-12, (name, dev)


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
