"""Instability detection (issue: a blown-up run must say so, with an actionable message).

Checks, every history row: non-finite positions or velocities; kinetic energy above the work
done by the walls (impossible in a damped system: energy is being created); particles far
outside the initial bounding box; bonds compressed beyond half their initial length; unbonded
contacts overlapping by more than half the smaller radius.

A particle far outside the box with no intact bond is an ejected fragment (spalling from a broken
specimen is physical, and a loose sphere squeezed out between plates can fly far): it is not an
error. It is stopped there (velocity and spin zeroed, so that it does not travel on for ever) and
counted in :attr:`Monitor.ejected`. A particle outside the box that is still bonded is an error.
"""
from __future__ import annotations

import numpy as np

from .errors import InstabilityError


class Monitor:
    def __init__(self, sim, energy_factor: float = 2.0, box_factor: float = 1.0,
                 min_stretch: float = 0.5, max_overlap: float = 0.5):
        x = sim.p.x
        lo, hi = x.min(axis=0), x.max(axis=0)
        span = (hi - lo).max()
        self.lo, self.hi = lo - box_factor * span, hi + box_factor * span
        self.energy_factor = energy_factor
        self.min_stretch = min_stretch
        self.max_overlap = max_overlap
        self.e_floor = None
        self.ejected = np.zeros(len(x), dtype=bool)

    def _advice(self, sim) -> str:
        return (f"time step {sim.dt:.3g} s = {sim.dt / sim.critical_time_step:.2f} × the critical "
                f"estimate {sim.critical_time_step:.3g} s; reduce solver.safety_factor "
                f"(or solver.time_step)")

    def check(self, sim) -> None:
        p = sim.p
        bad = ~np.isfinite(p.x).all(axis=1) | ~np.isfinite(p.v).all(axis=1)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise InstabilityError(f"particle {k} has a non-finite position or velocity at step "
                                   f"{sim.step_count}: {self._advice(sim)}")
        out = ((p.x < self.lo) | (p.x > self.hi)).any(axis=1) & ~self.ejected
        if out.any():  # new ones only: the ejected stay out, and need no bond count every row
            b = sim.b
            ok = b.intact == 1
            bonded = (np.bincount(b.i[ok], minlength=p.n) + np.bincount(b.j[ok], minlength=p.n)) > 0
            self.ejected |= out & ~bonded
            out &= bonded
        p.v[self.ejected] = 0.0
        p.w[self.ejected] = 0.0
        if out.any():
            k = int(np.flatnonzero(out)[0])
            raise InstabilityError(f"particle {k} left the domain at step {sim.step_count} "
                                   f"(x = {p.x[k].tolist()} m): {self._advice(sim)}")
        ke = sim.kinetic_energy()
        if self.e_floor is None:
            # a scale below which energies are noise: ½ m (plate speed)² summed, or 1e-12 J
            self.e_floor = max(1e-12, 0.5 * float(p.m.sum()) * float(np.max(np.abs(sim.walls.velocity), initial=0.0)) ** 2)
        if ke > self.energy_factor * max(sim.work, 0.0) + 10.0 * self.e_floor:
            k = int(np.argmax(np.einsum("ij,ij->i", p.v, p.v) * p.m))
            raise InstabilityError(f"kinetic energy {ke:.3g} J exceeds the work done {sim.work:.3g} J "
                                   f"at step {sim.step_count} (fastest particle {k}): energy is being "
                                   f"created, the run is unstable: {self._advice(sim)}")
        c = sim.contacts
        if c is not None and len(c):
            r = sim.p.r
            ov = (r[c.i] + r[c.j] - c.dist) / np.minimum(r[c.i], r[c.j])
            k = int(np.argmax(ov))
            if ov[k] > self.max_overlap:
                raise InstabilityError(f"particles {int(c.i[k])} and {int(c.j[k])} overlap by "
                                       f"{ov[k]:.2f} of the smaller radius at step {sim.step_count}: "
                                       f"{self._advice(sim)}")
        b = sim.b
        if b.nb:
            stretch = b.dist / b.d0
            k = int(np.argmin(stretch))
            if stretch[k] < self.min_stretch:
                raise InstabilityError(f"bond {k} ({int(b.i[k])}-{int(b.j[k])}) is compressed to "
                                       f"{stretch[k]:.2f} of its length at step {sim.step_count}: "
                                       f"{self._advice(sim)}")
