"""Struct-of-arrays simulation state.

Every array is float64 (``[n, 3]``, ``[n, 3, 3]`` or ``[n]``) or int64 for indices, contiguous,
and owned by a plain dataclass so that the whole state can be checkpointed with ``numpy.savez``
(see :func:`ParticleState.arrays`).

Conventions
-----------
* Particle ``i``, bonded neighbour ``j``; the bond normal ``n`` points from ``j`` to ``i``.
* Forces stored per bond are the forces **on particle i**; particle j receives the opposite force.
* Stress tensors are positive in tension.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

IDX = np.int64


def _zeros3(n: int) -> np.ndarray:
    return np.zeros((n, 3), dtype=np.float64)


@dataclass
class ParticleState:
    """Per-particle state (SI units).

    x, v, w: position [m], velocity [m/s], angular velocity [rad/s], each ``[n, 3]``.
    f, t: force [N] and torque [N m] of the current step, ``[n, 3]``.
    r: radius [m]; m: mass [kg]; inertia: scalar moment of inertia [kg m^2]; volume:
    representative volume V_i [m^3] (DESIGN §1.2); all ``[n]``.
    sigma: averaged particle stress tensor of the last step [Pa], ``[n, 3, 3]`` (seed Eq. 1).
    skin: 1 for surface ("skin") particles, else 0, ``[n]`` int64.
    stress_source: index of the particle whose tensor this particle uses (itself for interior
    particles, an interior neighbour for skin particles), ``[n]`` int64.
    x0: reference (initial) positions [m], for displacement output and strain measures.
    """

    x: np.ndarray
    r: np.ndarray
    v: np.ndarray = None
    w: np.ndarray = None
    f: np.ndarray = None
    t: np.ndarray = None
    m: np.ndarray = None
    inertia: np.ndarray = None
    volume: np.ndarray = None
    sigma: np.ndarray = None
    skin: np.ndarray = None
    stress_source: np.ndarray = None
    x0: np.ndarray = None

    def __post_init__(self) -> None:
        self.x = np.ascontiguousarray(self.x, dtype=np.float64)
        self.r = np.ascontiguousarray(self.r, dtype=np.float64)
        n = self.n
        if self.x.shape != (n, 3):
            raise ValueError(f"x must have shape (n, 3), got {self.x.shape}")
        for name in ("v", "w", "f", "t"):
            if getattr(self, name) is None:
                setattr(self, name, _zeros3(n))
        if self.x0 is None:
            self.x0 = self.x.copy()
        if self.volume is None:
            self.volume = 4.0 / 3.0 * np.pi * self.r**3
        if self.m is None:
            self.m = np.ones(n)
        if self.inertia is None:
            self.inertia = 0.4 * self.m * self.r**2
        if self.sigma is None:
            self.sigma = np.zeros((n, 3, 3))
        if self.skin is None:
            self.skin = np.zeros(n, dtype=IDX)
        if self.stress_source is None:
            self.stress_source = np.arange(n, dtype=IDX)

    @property
    def n(self) -> int:
        return int(self.r.shape[0])

    def arrays(self) -> dict[str, np.ndarray]:
        """All arrays by field name (for checkpoints)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass
class BondState:
    """Per-bond state: the bonded pairs of the initial packing (DESIGN §1.1–1.8).

    i, j: particle indices, int64 ``[nb]`` (i < j).
    d0: initial centre distance [m]; area: contact area A [m^2] (frozen after set-up).
    kn, kt: normal and tangential stiffness [N/m] (k_n = E A / d0, k_t = G A / d0).
    kb, ktw: bending and torsional stiffness [N m/rad] (E I / d0, G J / d0).
    intact: 1 while the bond holds, 0 once broken (a broken bond is a frictional contact).
    normal: unit normal of the last step (from j to i), ``[nb, 3]``.
    ft: tangential spring force on i [N] (history, global frame), ``[nb, 3]``.
    fx: extra (non-local) shear force on i of the last step [N] (not integrated), ``[nb, 3]``.
    moment: bending + torsion moment on i [N m] (history, global frame), ``[nb, 3]``.
    force: total force on i of the last step [N]; torque_i / torque_j: torque on i and on j
    [N m]; all ``[nb, 3]`` (written by the bond kernel, gathered per particle).
    """

    i: np.ndarray
    j: np.ndarray
    d0: np.ndarray
    area: np.ndarray
    kn: np.ndarray = None
    kt: np.ndarray = None
    kb: np.ndarray = None
    ktw: np.ndarray = None
    intact: np.ndarray = None
    normal: np.ndarray = None
    ft: np.ndarray = None
    fx: np.ndarray = None
    moment: np.ndarray = None
    force: np.ndarray = None
    torque_i: np.ndarray = None
    torque_j: np.ndarray = None

    def __post_init__(self) -> None:
        self.i = np.ascontiguousarray(self.i, dtype=IDX)
        self.j = np.ascontiguousarray(self.j, dtype=IDX)
        self.d0 = np.ascontiguousarray(self.d0, dtype=np.float64)
        self.area = np.ascontiguousarray(self.area, dtype=np.float64)
        nb = self.nb
        for name in ("kn", "kt", "kb", "ktw"):
            if getattr(self, name) is None:
                setattr(self, name, np.zeros(nb))
        if self.intact is None:
            self.intact = np.ones(nb, dtype=IDX)
        for name in ("normal", "ft", "fx", "moment", "force", "torque_i", "torque_j"):
            if getattr(self, name) is None:
                setattr(self, name, _zeros3(nb))

    @property
    def nb(self) -> int:
        return int(self.i.shape[0])

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def nbytes_per_bond(self) -> float:
        """Memory of the bond arrays per bond [bytes]."""
        return sum(a.nbytes for a in self.arrays().values()) / max(self.nb, 1)
