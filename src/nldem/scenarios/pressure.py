"""A confining pressure on the lateral surface of a cylindrical specimen (DESIGN §6.5), applied
as external forces on the spheres that form its current outer surface (no rigid sleeve: the
"membrane" follows the specimen as it bulges and cracks).

Surface detection (:meth:`LateralPressure.update_surface`): radial binning of the cylinder's
lateral surface into cells of (θ, z), about one mean sphere diameter on a side:
``n_θ = round(π D / d̄)`` cells around, ``n_z = round(H / d̄)`` along the axis over the current
height H (between the current lowest and highest sphere surfaces). Each sphere falls in the cell
of its centre's (θ, z) about the current axis (the mean x, y of the particles); the outermost
sphere of each cell (largest ρ + r, ρ its centre's distance from the axis) is the exposed one.
It gets the cell's lateral area and the outward radial normal at its centre:

    a_k = Δθ · Δz · R_k · n_cells / n_occupied,   R_k = R₀ + (ρ_k − ρ₀_k),   n_k = e_r(θ_k),

Δθ = 2π/n_θ, Δz = H/n_z, R₀ = D/2 the nominal radius, ρ₀_k the sphere's initial distance from
the initial axis: R_k is the nominal surface moved out by that sphere's radial displacement, so
Σ a_k = 2π R̄ H, the current lateral area of a barrel of mean radius R̄ (a bulge makes its cells
larger; the area of empty cells, rare at one diameter per cell, is shared out among the occupied
ones). The force on it is F_k = −p(t) a_k n_k, applied at its centre through ``sim.p.f_ext``
(its work is external work of the energy budget).

Why binning rather than a convex hull or an alpha shape (scipy.spatial): a hull skips every
sphere in a concavity (a crack mouth, the waist of a barrel), and its facet areas must be shared
out to spheres anyway; an alpha shape needs a radius to tune and costs O(n log n) in 3-D with a
Delaunay triangulation. Binning is O(n) numpy, has no parameter besides the cell size, gives
every cell an owner, and its area bookkeeping is exact by construction. Its limit: a cylinder
only (the lateral surface of a body round an axis), and a crack narrower than a cell is bridged,
as a rubber membrane bridges it.

How often: the owners and areas are found again every ``loading.surface_every`` history rows
(and at the first row); the magnitude p(t) and the normals of the owners are refreshed at every
history row (``output.history_every`` steps). In between the forces are constant.

Ramp: p(t) = p · s(t/T), s(τ) = τ²(3 − 2τ) for 0 ≤ τ ≤ 1 (smoothstep: zero rate at both ends,
no shock), 1 after; T = ``loading.confinement_ramp``. A ramp shorter than
:data:`MIN_RAMP_STEPS` time steps or than one P-wave transit of the diameter (D/√(E/ρ)) is
refused (ConfigError naming the key) before the run.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError

#: the shortest ramp accepted, in time steps
MIN_RAMP_STEPS = 100


def smoothstep(tau: float) -> float:
    """s(τ) = τ²(3 − 2τ) on [0, 1], 0 before, 1 after."""
    if tau <= 0.0:
        return 0.0
    if tau >= 1.0:
        return 1.0
    return tau * tau * (3.0 - 2.0 * tau)


def check_ramp(ramp: float, dt: float, diameter: float, young: float, density: float,
               key: str = "loading.confinement_ramp") -> None:
    """Refuse a ramp time ``ramp`` [s] too fast for the time step ``dt`` [s] (fewer than
    MIN_RAMP_STEPS steps) or for the specimen (shorter than one P-wave transit of the diameter
    [m], c = √(E/ρ), E [Pa], ρ [kg/m³])."""
    transit = diameter / math.sqrt(young / density)
    if ramp < MIN_RAMP_STEPS * dt:
        raise ConfigError(f"{key} = {ramp!r}: too fast for the time step {dt:.3g} s: must be "
                          f">= {MIN_RAMP_STEPS} steps = {MIN_RAMP_STEPS * dt:.3g} s")
    if ramp < transit:
        raise ConfigError(f"{key} = {ramp!r}: shorter than one P-wave transit of the diameter "
                          f"({transit:.3g} s): the pressure would hit the specimen as a shock")


class LateralPressure:
    """Pressure ``p`` [Pa] (compression positive) on the lateral surface of a cylinder of
    nominal diameter ``diameter`` [m] with axis z, ramped over ``ramp`` [s] from ``t_start`` [s].

    ``cell``: the cell edge [m] (default: the mean sphere diameter); ``surface_every``: rows
    between surface detections. After :meth:`apply`: ``owners`` (particle indices of the
    exposed spheres), ``areas`` [m²], ``normals`` (outward, [k, 3]), ``lateral_area`` [m²] and
    ``radius`` [m] (mean R_k), ``height`` [m]."""

    def __init__(self, p: float, diameter: float, ramp: float, t_start: float = 0.0,
                 cell: float | None = None, surface_every: int = 10):
        self.p = float(p)
        self.diameter = float(diameter)
        self.ramp = float(ramp)
        self.t_start = float(t_start)
        self.cell = cell
        self.surface_every = max(1, int(surface_every))
        self._rows = 0
        self.owners = None
        self.areas = None
        self.normals = None
        self.lateral_area = 0.0
        self.radius = 0.5 * self.diameter
        self.height = 0.0
        self.empty_cells = 0

    def pressure(self, t: float) -> float:
        """p(t) [Pa] of the ramp."""
        if self.ramp <= 0:
            return self.p if t >= self.t_start else 0.0
        return self.p * smoothstep((t - self.t_start) / self.ramp)

    def update_surface(self, x, r, x0) -> None:
        """Find the exposed spheres and their areas (module docstring) from the positions
        ``x`` [m], radii ``r`` [m] and initial positions ``x0`` [m]."""
        if self.cell is None:
            self.cell = 2.0 * float(np.mean(r))
        axis = x[:, :2].mean(axis=0)
        axis0 = x0[:, :2].mean(axis=0)
        d = x[:, :2] - axis
        rho = np.hypot(d[:, 0], d[:, 1])
        rho0 = np.hypot(*(x0[:, :2] - axis0).T)
        theta = np.arctan2(d[:, 1], d[:, 0])
        zlo = float(np.min(x[:, 2] - r))
        zhi = float(np.max(x[:, 2] + r))
        h = zhi - zlo
        nth = max(8, int(round(math.pi * self.diameter / self.cell)))
        nz = max(1, int(round(h / self.cell)))
        it = np.minimum(((theta + math.pi) / (2 * math.pi) * nth).astype(np.int64), nth - 1)
        iz = np.clip(((x[:, 2] - zlo) / h * nz).astype(np.int64), 0, nz - 1)
        cell = iz * nth + it
        outer = rho + r
        order = np.lexsort((outer, cell))  # by cell, outermost last
        cs = cell[order]
        last = np.flatnonzero(np.r_[cs[1:] != cs[:-1], True])
        own = order[last]
        ncell = nth * nz
        self.empty_cells = ncell - len(own)
        rk = 0.5 * self.diameter + (rho[own] - rho0[own])
        self.owners = own
        self.areas = (2 * math.pi / nth) * (h / nz) * rk * (ncell / len(own))
        self.height = h
        self.radius = float(np.mean(rk))
        self.lateral_area = float(np.sum(self.areas))
        self.n_theta, self.n_z = nth, nz

    def apply(self, sim) -> float:
        """Set ``sim.p.f_ext`` for the pressure at ``sim.time`` (detecting the surface again
        every ``surface_every`` calls); return p(t) [Pa]."""
        p = sim.p
        if self.owners is None or self._rows % self.surface_every == 0:
            self.update_surface(p.x, p.r, p.x0)
        self._rows += 1
        axis = p.x[:, :2].mean(axis=0)
        d = p.x[self.owners, :2] - axis
        rho = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-300)
        nrm = np.zeros((len(self.owners), 3))
        nrm[:, 0] = d[:, 0] / rho
        nrm[:, 1] = d[:, 1] / rho
        self.normals = nrm
        pt = self.pressure(sim.time)
        p.f_ext[:] = 0.0
        p.f_ext[self.owners] = -pt * self.areas[:, None] * nrm
        return pt

    def applied(self, sim) -> float:
        """The pressure actually applied [Pa]: Σ (−F_k · e_r,k) / (2π R̄ H), the inward radial
        force of f_ext over the current lateral area of the mean radius R̄ and height H."""
        if self.owners is None or self.height <= 0:
            return 0.0
        f = sim.p.f_ext[self.owners]
        radial = -np.sum(f[:, 0] * self.normals[:, 0] + f[:, 1] * self.normals[:, 1])
        return float(radial / (2 * math.pi * self.radius * self.height))


def _sym(a):
    return 0.5 * (a + np.swapaxes(a, -1, -2))


def mean_stress_tensor(sim, boundary=None) -> np.ndarray:
    """The volume average of the particles' own stress tensors (seed Eq. 1: σ_i =
    (1/V_i) Σ_c F_c ⊗ l_c over every contact of i, the membrane of ``boundary`` being one:
    its force F_k = −p a_k n_k at the sphere's surface point, lever l = r_k n_k), [3, 3] [Pa],
    positive in tension:

        σ̄ = [Σ_i sym(Σ_c F_c ⊗ l_c)_i + Σ_k sym(F_k ⊗ r_k n_k)] / Σ_i V_i.

    By the virial theorem this is, at rest, −(1/V) Σ x ⊗ F over the boundary forces at their
    points of action (the plates' at the sphere surfaces, the pressure's at the owners' outer
    points): −p I for a pressure p all round. The tensors the law uses (``sim.p.sigma``) differ
    on the skin, whose particles take an interior neighbour's (see :func:`law_stress_tensor`).
    ``sim.p.sraw`` holds Σ F ⊗ l of the last step, walls included."""
    p = sim.p
    tot = _sym(p.sraw).sum(axis=0)
    if boundary is not None and boundary.owners is not None:
        own = boundary.owners
        f = p.f_ext[own]
        lev = p.r[own, None] * boundary.normals
        tot = tot + _sym(np.einsum("ij,ik->jk", f, lev))
    return tot / np.sum(p.volume)


def law_stress_tensor(sim, mask=None) -> np.ndarray:
    """Σ V_i σ_i / Σ V_i [Pa] of the tensors the law uses (``sim.p.sigma``: the skin particles
    take an interior neighbour's), over ``mask`` (default: every particle), [3, 3]."""
    p = sim.p
    v = p.volume if mask is None else p.volume[mask]
    s = p.sigma if mask is None else p.sigma[mask]
    return np.einsum("i,ijk->jk", v, s) / np.sum(v)


def radial_stress(sim, boundary=None, mask=None) -> float:
    """The volume-averaged radial stress σ_rr [Pa] (positive in tension) of the particles' own
    tensors, as :func:`mean_stress_tensor` (the membrane a contact of its owners): each
    particle's tensor projected on its own radial direction e_r about the current axis,
    [Σ_i e_r·sym(Σ F⊗l)_i·e_r + Σ_k r_k F_k·n_k] / Σ V_i (a particle on the axis takes
    ½(σ_xx + σ_yy)). ``mask``: only those particles (and the membrane forces on them), e.g. the
    middle half of the height, away from the plates' friction."""
    p = sim.p
    sel = np.ones(p.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    d = p.x[:, :2] - p.x[:, :2].mean(axis=0)
    rho = np.hypot(d[:, 0], d[:, 1])
    s = _sym(p.sraw)
    srr = 0.5 * (s[:, 0, 0] + s[:, 1, 1])
    ok = rho > 1e-12
    c, sn = d[ok, 0] / rho[ok], d[ok, 1] / rho[ok]
    srr[ok] = c * c * s[ok, 0, 0] + 2 * c * sn * s[ok, 0, 1] + sn * sn * s[ok, 1, 1]
    tot = float(np.sum(srr[sel]))
    if boundary is not None and boundary.owners is not None:
        keep = sel[boundary.owners]
        own = boundary.owners[keep]
        tot += float(np.sum(p.r[own] * np.einsum("ij,ij->i", p.f_ext[own],
                                                     boundary.normals[keep])))
    return tot / float(np.sum(p.volume[sel]))
