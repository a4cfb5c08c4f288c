"""Direct tension with clamped ends (DESIGN §6.5): the spheres whose surface lies within
``loading.clamp_depth`` of the lowest (highest) sphere surface are clamped to the bottom (top)
"plate": they move at −v/2 (+v/2) along z with no spin (``sim.p.fixed``, ``sim.p.v_fixed``),
v = ``loading.velocity`` (0.05 m/s, the paper's UCS rate). No walls.

Load: the force that holds a clamped set on its track is external; the specimen pulls on it
with Σ f (the bond, contact forces on its particles of the step; forces between two particles of
the same set cancel). The tensile load is F = ½(Σ_bottom f_z − Σ_top f_z) (> 0 in tension: the
specimen pulls the top set down, the bottom set up), the stress σ = F / (π D²/4) and the strain
= clamp separation increase / (L₀ − 2 d_c) (L₀ the packing's height, d_c the clamp depth: the
free length between the clamped ends). Positive in tension here. Peak and
stop rule: :mod:`nldem.scenarios.loadtest`.
"""
from __future__ import annotations

import math

import numpy as np

from .loadtest import LoadTest, linear_fit


class Tension(LoadTest):
    name = "tension"
    gauge_attr = "gauge"
    columns = ("step", "time", "strain", "stress", "broken_bonds", "kinetic_energy")

    def walls(self, specimen, packing):
        p = specimen.particles
        depth = self.cfg["loading"]["clamp_depth"]
        lo = p.x[:, 2] - p.r
        hi = p.x[:, 2] + p.r
        self.length = float(hi.max() - lo.min())
        self.gauge = self.length - 2.0 * depth
        self.bottom = np.flatnonzero(lo <= lo.min() + depth)
        self.top = np.flatnonzero(hi >= hi.max() - depth)
        d = self.cfg["specimen"]["diameter"]
        self.area = math.pi * d * d / 4.0
        return []

    def start(self, sim) -> None:
        super().start(sim)
        v = self.cfg["loading"]["velocity"]
        p = sim.p
        p.fixed[self.bottom] = 1
        p.fixed[self.top] = 1
        p.v_fixed[self.bottom] = (0.0, 0.0, -0.5 * v)
        p.v_fixed[self.top] = (0.0, 0.0, 0.5 * v)
        self._z0 = (float(np.mean(p.x[self.bottom, 2])), float(np.mean(p.x[self.top, 2])))

    def load(self, sim) -> float:
        f = sim.p.f
        return 0.5 * (np.sum(f[self.bottom, 2]) - np.sum(f[self.top, 2])) / self.area

    def strain(self, sim) -> float:
        x = sim.p.x
        gap = float(np.mean(x[self.top, 2]) - np.mean(x[self.bottom, 2]))
        return (gap - (self._z0[1] - self._z0[0])) / self.gauge

    def summarize(self, sim, history) -> dict:
        k = int(np.argmax(history["stress"]))
        young = linear_fit(history["strain"][:k + 1], history["stress"][:k + 1], 0.1, 0.5,
                           self.peak)
        out = {"peak_stress": self.peak, "young_modulus": young,
               "tensile_strength_input": self.cfg["failure"]["tensile_strength"],
               "clamped_particles": int(len(self.bottom) + len(self.top))}
        out.update(self.summarize_peak(history))
        return out

    def plot(self, sim, history, path) -> None:
        from ..plots import curve

        curve(history["strain"], history["stress"] / 1e6, "axial strain [-]",
              "tensile stress [MPa]", "direct tension: stress vs strain", path)
        self.damage_plot(sim, path.with_name("tension_damage.png"), normal_axis=1)
