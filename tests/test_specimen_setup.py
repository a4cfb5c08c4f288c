"""Bonds, areas, volumes and the particle stress tensor on regular and random packings."""
import numpy as np
import pytest

from nldem.bonds.areas import paper_areas, polyhedron_factor, representative_volumes
from nldem.bonds.build import remove_inside, tolerance_for_coordination
from nldem.bonds.setup import bonded_specimen
from nldem.material import LawOptions, Material
from nldem.simulation import Simulation
from nldem.testing import box_sdf, fcc_block
from nldem.walls.plane import WallSet

R = 1e-3
MAT = Material(40e9, 0.2, 2400.0)


def fcc_specimen(area="paper", cells=4):
    x = fcc_block(cells, cells, cells, R)
    r = np.full(len(x), R)
    lo, hi = x.min(0) - R, x.max(0) + R
    return x, r, bonded_specimen(x, r, MAT, tolerance=1e-3 * R, area=area, sdf=box_sdf(lo, hi),
                                 specimen_volume=len(x) * 4 * np.sqrt(2) * R**3)


def test_polyhedron_factor_table_ends():
    assert polyhedron_factor(np.array([4, 6, 12, 20, 25])).tolist() == [3.30797, 1.90986, 1.32503, 1.20657, 1.15]


def test_fcc_interior_areas_and_volumes_match_the_rhombic_dodecahedron():
    x, r, sp = fcc_specimen()
    p, b = sp.particles, sp.bonds
    cnt = np.bincount(b.i, minlength=p.n) + np.bincount(b.j, minlength=p.n)
    interior = (p.skin == 0) & (cnt == 12)
    assert interior.sum() > 10
    both = interior[b.i] & interior[b.j]
    # geometric face of the FCC Voronoi cell (rhombic dodecahedron about a sphere of radius R):
    # area √2 R², cell volume 4√2 R³. The paper's f(12) is the pentagonal dodecahedron's factor,
    # 1.9% below the rhombic one, so the rule is within 2% of geometry.
    np.testing.assert_allclose(b.area[both], np.sqrt(2) * R**2, rtol=0.02)
    np.testing.assert_allclose(p.volume[interior], 4 * np.sqrt(2) * R**3, rtol=0.02)
    np.testing.assert_allclose(p.m[interior], MAT.density * p.volume[interior])
    np.testing.assert_allclose(p.inertia, 0.4 * p.m * p.r**2)


def test_volume_consistent_option_fills_the_specimen():
    x, r, sp = fcc_specimen(area="consistent")
    vspec = len(x) * 4 * np.sqrt(2) * R**3
    assert sp.particles.volume.sum() == pytest.approx(vspec, rel=1e-9)
    assert sp.particles.m.sum() == pytest.approx(MAT.density * vspec, rel=1e-9)


def test_areas_are_symmetric_by_construction_and_volume_floored():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 0.01, size=(300, 3))
    r = rng.uniform(4e-4, 8e-4, size=300)
    keep = remove_inside(x, r)
    x, r = x[keep], r[keep]
    tol = tolerance_for_coordination(x, r, 6.0)
    from nldem.bonds.pairs import coordination, find_pairs
    bi, bj, d0 = find_pairs(x, r, tol)
    assert 2 * len(bi) / len(r) >= 6.0
    skin = (rng.uniform(size=len(r)) < 0.3).astype(np.int64)
    a = paper_areas(r, bi, bj, d0, skin)
    assert np.all(a > 0)
    v = representative_volumes(r, bi, bj, d0, a)
    assert np.all(v >= 4 / 3 * np.pi * r**3 * (1 - 1e-12))


def test_spheres_inside_others_are_removed():
    x = np.array([[0, 0, 0], [0.2e-3, 0, 0], [2e-3, 0, 0]], dtype=float)
    r = np.array([1e-3, 0.3e-3, 1e-3])
    assert remove_inside(x, r).tolist() == [0, 2]


def _evaluate_static(sim, iterations=60):
    for _ in range(iterations):
        sim.compute_forces()


def test_affine_strain_gives_the_continuum_stress_on_fcc():
    """Positions deformed affinely (uniaxial stress state); with both non-local terms the
    self-consistent particle tensor (forces re-evaluated at fixed positions) equals C:ε."""
    x, r, sp = fcc_specimen()
    p, b = sp.particles, sp.bonds
    eps = 1e-4
    strain = np.diag([-MAT.poisson_ratio * eps, -MAT.poisson_ratio * eps, eps])
    p.x[:] = p.x0 @ (np.eye(3) + strain).T
    sim = Simulation(p, b, WallSet([], p.n), LawOptions(restitution=1.0).table(MAT), 1e-9)
    _evaluate_static(sim)
    cnt = np.bincount(b.i, minlength=p.n) + np.bincount(b.j, minlength=p.n)
    interior = (p.skin == 0) & (cnt == 12)
    mean = p.sigma[interior].mean(axis=0)
    expect = np.diag([0.0, 0.0, MAT.young_modulus * eps])
    assert np.abs(mean - expect).max() < 0.02 * MAT.young_modulus * eps


def test_rigid_rotation_produces_no_bond_force():
    """A bonded block rotated rigidly by 90° over many steps (kinematically driven): bond forces
    stay at round-off level, and a pre-stressed block's forces turn with it."""
    x, r, sp = fcc_specimen(cells=3)
    p, b = sp.particles, sp.bonds
    sim = Simulation(p, b, WallSet([], p.n), LawOptions(restitution=1.0).table(MAT), 1e-7)
    axis = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
    nsteps = 2000
    omega = (np.pi / 2) / (nsteps * sim.dt)
    kscale = b.kn.max() * R

    def rot(theta):
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        return np.eye(3) + np.sin(theta) * k + (1 - np.cos(theta)) * k @ k

    for s in range(1, nsteps + 1):
        q = rot(omega * sim.dt * s)
        p.x[:] = p.x0 @ q.T
        p.w[:] = omega * axis
        p.v[:] = np.cross(omega * axis, p.x)
        sim.compute_forces()
    # relative velocities vanish at every contact point, so nothing is loaded
    assert np.abs(b.force).max() < 1e-9 * kscale
    assert np.abs(b.moment).max() < 1e-9 * kscale * R


def test_spring_histories_turn_with_a_rigid_rotation():
    x, r, sp = fcc_specimen(cells=3)
    p, b = sp.particles, sp.bonds
    sim = Simulation(p, b, WallSet([], p.n),
                     LawOptions(restitution=1.0, poisson_term=False, shear_term=False).table(MAT), 1e-7)
    rng = np.random.default_rng(1)
    ft = rng.normal(size=(b.nb, 3))
    ft -= np.sum(ft * b.normal, axis=1)[:, None] * b.normal
    b.ft[:] = ft
    mom = rng.normal(size=(b.nb, 3))
    b.moment[:] = mom
    axis = np.array([0.0, 0.6, 0.8])
    nsteps = 3000
    omega = (np.pi / 2) / (nsteps * sim.dt)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    for s in range(1, nsteps + 1):
        th = omega * sim.dt * s
        q = np.eye(3) + np.sin(th) * k + (1 - np.cos(th)) * k @ k
        p.x[:] = p.x0 @ q.T
        p.w[:] = omega * axis
        p.v[:] = np.cross(omega * axis, p.x)
        sim.compute_forces()
    np.testing.assert_allclose(b.ft, ft @ q.T, atol=1e-6)
    np.testing.assert_allclose(b.moment, mom @ q.T, atol=1e-6)


def test_volume_consistent_masses_on_a_random_packing():
    """Random cylinder packing: with the volume-consistent option Σ m = ρ × specimen volume;
    the paper's rule alone fills a fraction of it (reported, ~0.9 here)."""
    from nldem.packing import cached_pack, make_shape

    shape = make_shape("cylinder", diameter=0.05, height=0.1)
    pk = cached_pack(shape, 1000, seed=0)
    sp = bonded_specimen(pk.x, pk.r, MAT, coordination=10.0, area="consistent", sdf=shape.sdf,
                         specimen_volume=shape.volume)
    assert sp.particles.m.sum() == pytest.approx(MAT.density * shape.volume, rel=0.01)
    assert 0.75 < sp.paper_volume_fraction < 1.0
    assert 2 * sp.bonds.nb / sp.particles.n == pytest.approx(10.0, abs=0.01)


def test_max_magnitude_symmetrisation_keeps_the_larger_off_diagonal_entry():
    from nldem.assembly._kernels import finish_stress
    from nldem.state import ParticleState

    sraw = np.array([[[1.0, 2.0, -5.0], [-3.0, 4.0, 0.5], [1.0, 0.25, 6.0]]])
    P = ParticleState(x=np.zeros((1, 3)), r=np.ones(1), volume=np.array([2.0]), sraw=sraw)
    sig = P.sigma
    finish_stress(P.kernel(), True)
    np.testing.assert_allclose(sig[0], np.array([[1, -3, -5], [-3, 4, 0.5], [-5, 0.5, 6]]) / 2.0)
    finish_stress(P.kernel(), False)
    np.testing.assert_allclose(sig[0], 0.5 * (sraw[0] + sraw[0].T) / 2.0)


def test_cundall_local_damping_removes_energy_of_a_free_oscillation():
    from nldem.testing import bond_pair

    energies = []
    for alpha in (0.0, 0.3):
        s = bond_pair(options=LawOptions(restitution=1.0, poisson_term=False, shear_term=False))
        s.local_damping = alpha
        s.p.v[0, 0], s.p.v[1, 0] = 1e-2, -1e-2
        s.run(2000)
        energies.append(s.kinetic_energy() + 0.5 * s.b.kn[0] * (np.linalg.norm(s.p.x[0] - s.p.x[1]) - s.b.d0[0]) ** 2)
    assert energies[1] < 0.01 * energies[0]
