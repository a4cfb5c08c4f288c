"""Rigid cylinders as walls (three-point bending: two supports and a load roller).

A cylinder of radius R about the axis segment of centre c, unit direction a and length L
translates at a prescribed velocity. Sphere i (centre x, radius r) touches it where the distance
from x to the segment, h_a = |x − c − s a| with s = clamp((x − c)·a, −L/2, L/2), is below R + r:
overlap δ = r − (h_a − R). The contact normal is n = (x − c − s a)/h_a (from the axis to the
sphere, into the specimen), the contact point on the cylinder's surface at the distance
h = h_a − R from the sphere's centre; from there on the contact is that of a plane wall with
normal n at distance h (:func:`nldem.walls._kernels.wall_forces`, the same pair functions:
linear k_n = E π r, Coulomb friction, dashpot). The cylinder does not spin. Its reaction and
work are those of any wall.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class CylinderWall:
    """A rigid cylinder: ``point`` [m] the centre of its axis segment, ``axis`` its direction,
    ``radius`` R [m], ``length`` L [m] of the axis segment (a finite cylinder with
    hemispherical-distance ends), ``velocity`` [m/s], Coulomb ``friction`` μ."""

    point: np.ndarray
    axis: np.ndarray
    radius: float
    length: float
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    friction: float = 0.1
    name: str = "cylinder"
    kind: int = 1
    inner_radius: float = 0.0
    outer_radius: float = np.inf

    def __post_init__(self) -> None:
        self.point = np.asarray(self.point, dtype=np.float64).copy()
        a = np.asarray(self.axis, dtype=np.float64)
        self.axis = a / np.linalg.norm(a)
        self.velocity = np.asarray(self.velocity, dtype=np.float64).copy()
        if not (self.radius > 0 and self.length > 0):
            raise ValueError(f"cylinder {self.name!r}: radius and length must be > 0, got "
                             f"{self.radius}, {self.length}")

    @property
    def normal(self) -> np.ndarray:
        """The axis (what WallSet stores in its ``normal`` column for a cylinder)."""
        return self.axis
