"""Test rigs shared by the test suite and by later laws (MercuryDPM-style single-contact rig)."""
from __future__ import annotations

import numpy as np

from .bonds.setup import set_stiffness
from .material import LawOptions, Material
from .simulation import Simulation
from .state import BondState, ParticleState
from .walls.plane import WallSet


def bond_pair(radius: float = 1e-3, gap: float = 0.0, area: float | None = None,
              material: Material | None = None, options: LawOptions | None = None,
              dt: float = 1e-8, mass: float = 1e-5, direction=(1.0, 0.0, 0.0)) -> Simulation:
    """Two equal spheres bonded along ``direction`` (particle 0 = i at +d/2, 1 = j at −d/2),
    stress-free, no walls, undamped unless ``options.restitution`` < 1 says otherwise."""
    material = material or Material()
    options = options or LawOptions(restitution=1.0)
    n = np.asarray(direction, dtype=np.float64)
    n /= np.linalg.norm(n)
    d0 = 2.0 * radius + gap
    x = np.array([0.5 * d0 * n, -0.5 * d0 * n])
    r = np.full(2, radius)
    m = np.full(2, mass)
    parts = ParticleState(x=x, r=r, m=m, inertia=0.4 * m * r**2)
    a = np.pi * radius**2 if area is None else area
    bonds = BondState(i=np.array([0]), j=np.array([1]), d0=np.array([d0]), area=np.array([a]))
    bonds.normal[0] = n
    set_stiffness(bonds, material)
    return Simulation(parts, bonds, WallSet([], 2), options.table(material), dt)


def fcc_block(nx: int, ny: int, nz: int, radius: float = 1e-3) -> np.ndarray:
    """Centres of touching spheres of ``radius`` on an FCC lattice, nx×ny×nz cubic cells,
    cube edge a = 2√2·R, centred on the origin."""
    a = 2.0 * np.sqrt(2.0) * radius
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) * a
    g = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), -1)
    pts = (g.reshape(-1, 1, 3) * a + base[None]).reshape(-1, 3)
    return pts - pts.mean(axis=0)


def box_sdf(lo, hi):
    """Signed distance of an axis-aligned box (negative inside), vectorised."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)

    def sdf(p):
        q = np.maximum(lo - p, p - hi)
        out = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return out + np.minimum(q.max(axis=1), 0.0)

    return sdf


class PairRig:
    """Single-pair rig for the scalar pair functions of :mod:`nldem._pair` and
    :mod:`nldem.bonds._law`: two spheres i, j given by centre [m], radius [m], velocity [m/s]
    and spin [rad/s], and the pair quantities those functions take, computed by them in the
    order the kernels use (frame, branch lengths, contact-point velocity). Every attribute is a
    float or a 3-tuple, so a test can hand-compute each function's value from them."""

    def __init__(self, xi=(1e-3, 0.0, 0.0), xj=(-1e-3, 0.0, 0.0), ri=1e-3, rj=1e-3,
                 vi=(0.0, 0.0, 0.0), vj=(0.0, 0.0, 0.0), wi=(0.0, 0.0, 0.0), wj=(0.0, 0.0, 0.0),
                 contact_point="mid-gap"):
        from ._pair import contact_velocity, pair_frame

        t3 = lambda a: tuple(float(c) for c in a)  # noqa: E731
        self.xi, self.xj, self.vi, self.vj = t3(xi), t3(xj), t3(vi), t3(vj)
        self.wi, self.wj = t3(wi), t3(wj)
        self.ri, self.rj = float(ri), float(rj)
        self.d, self.n = pair_frame(self.xi, self.xj)
        if contact_point == "mid-gap":   # bonds: centre of i to the middle of the gap
            self.ai = 0.5 * (self.d + self.ri - self.rj)
        elif contact_point == "overlap":  # unbonded contacts: the middle of the overlap
            self.ai = self.ri - 0.5 * (self.ri + self.rj - self.d)
        else:
            raise ValueError(f"contact_point = {contact_point!r}: 'mid-gap' or 'overlap'")
        self.aj = self.d - self.ai
        self.dvn, self.dvt = contact_velocity(self.vi, self.wi, self.vj, self.wj, self.n,
                                              self.ai, self.aj)


def run_to_end(scen, sim, every: int = 10) -> dict:
    """A built scenario (``nldem.scenarios.runner.build``) run by hand, without the runner's
    output: a history row every ``every`` steps until its stop rule or its largest time.
    Returns {column: array} over the scenario's history columns (nan where a row lacks one)."""
    hist = {c: [] for c in scen.history_columns}
    while True:
        sim.run(every)
        row = scen.history_row(sim)
        for c in hist:
            hist[c].append(row.get(c, np.nan))
        if scen.should_stop(sim, hist) or sim.time >= scen.max_time():
            break
    return {c: np.asarray(v) for c, v in hist.items()}
