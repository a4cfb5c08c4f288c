"""Plain-numpy reference of the unbonded contact law (readable; tests check the numba kernel
:func:`nldem.contacts._kernels.contact_forces` against it). Same equations, vectorised over
pairs, new arrays returned. Slow, for verification only."""
from __future__ import annotations

import numpy as np

from ..bonds.reference import _rot_about, _rot_minimal
from ..material import GAMMA, HERTZ, MU, NU, SHEAR_MOD, YOUNG


def contact_forces_reference(x, v, w, r, m, ci, cj, ft, normal, law, dt) -> dict:
    """Elastic force on i, damping force on i, torques on i and j, updated ft and normal."""
    young, gmod, nu, mu, gamma = law[YOUNG], law[SHEAR_MOD], law[NU], law[MU], law[GAMMA]
    dx = x[ci] - x[cj]
    d = np.linalg.norm(dx, axis=1)
    n = dx / d[:, None]
    ov = r[ci] + r[cj] - d
    on = ov > 0
    ai = r[ci] - 0.5 * ov
    aj = d - ai
    spin = 0.5 * np.sum((w[ci] + w[cj]) * n, axis=1) * dt
    had = np.any(ft != 0.0, axis=1)
    t = np.where(had[:, None], _rot_about(_rot_minimal(ft, normal, n), n, spin), ft)
    t = t - np.sum(t * n, axis=1)[:, None] * n
    dv = (v[ci] + np.cross(w[ci], -n * ai[:, None])) - (v[cj] + np.cross(w[cj], n * aj[:, None]))
    dvn = np.sum(dv * n, axis=1)
    dvt = dv - dvn[:, None] * n
    ovp = np.maximum(ov, 0.0)
    if law[HERTZ] != 0.0:
        rstar = r[ci] * r[cj] / (r[ci] + r[cj])
        estar = young / (2.0 * (1.0 - nu**2))
        gstar = gmod / (2.0 * (2.0 - nu))
        kn = 2.0 * estar * np.sqrt(rstar * ovp)
        fn = 4.0 / 3.0 * estar * np.sqrt(rstar) * ovp**1.5
        kt = 8.0 * gstar * np.sqrt(rstar * ovp)
    else:
        kn = young * np.pi * 0.25 * (r[ci] + r[cj])
        fn = kn * ovp
        kt = kn * gmod / young
    mstar = m[ci] * m[cj] / (m[ci] + m[cj])
    cn = 2.0 * gamma * np.sqrt(mstar * kn)
    ct = 2.0 * gamma * np.sqrt(2.0 / 7.0 * mstar * kt)
    t = t - kt[:, None] * dvt * dt
    tmag = np.linalg.norm(t, axis=1)
    cap = mu * fn
    slide = tmag > cap
    t = np.where(slide[:, None], t * (cap / np.where(tmag > 0, tmag, 1.0))[:, None], t)
    ct = np.where(slide, 0.0, ct)
    t = np.where(on[:, None], t, 0.0)
    force = np.where(on[:, None], fn[:, None] * n + t, 0.0)
    fdamp = np.where(on[:, None], -cn[:, None] * dvn[:, None] * n - ct[:, None] * dvt, 0.0)
    q = np.where(on[:, None], t - ct[:, None] * dvt, 0.0)
    return {"force": force, "fdamp": fdamp, "ft": t, "normal": n,
            "torque_i": np.cross(-n * ai[:, None], q), "torque_j": np.cross(n * aj[:, None], -q)}
