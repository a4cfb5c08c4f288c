"""The scalar pair functions shared by the bond, contact and wall kernels (nldem._pair,
nldem.bonds._law), each on its own through nldem.testing.PairRig, against hand-computed values."""
import math

import numpy as np
import pytest

from nldem import _pair as pf
from nldem.bonds import _law as law
from nldem.material import damping_ratio
from nldem.testing import PairRig


def test_frame_is_the_unit_normal_from_j_to_i_and_the_centre_distance():
    rig = PairRig(xi=(3e-3, 4e-3, 0.0), xj=(0.0, 0.0, 0.0), ri=2e-3, rj=3e-3)
    assert rig.d == pytest.approx(5e-3, rel=1e-15)
    np.testing.assert_allclose(rig.n, (0.6, 0.8, 0.0), rtol=1e-15)
    # mid-gap point: a_i = (d + R_i − R_j)/2 = 2 mm, a_j = 3 mm (gap 0)
    assert (rig.ai, rig.aj) == pytest.approx((2e-3, 3e-3), rel=1e-12)


def test_contact_point_velocity_of_rolling_and_sliding():
    # i rolls on j without slip: v_i = ω × (R n) with j at rest, so the contact point is still
    R = 1e-3
    n = (1.0, 0.0, 0.0)
    w = (0.0, 0.0, 50.0)
    v = tuple(np.cross(w, np.array(n) * R))  # (0, 0.05, 0)
    rig = PairRig(xi=(R, 0, 0), xj=(-R, 0, 0), vi=v, wi=w)
    assert rig.dvn == 0.0 and np.allclose(rig.dvt, 0.0, atol=1e-15)  # rounding of 0.05 m/s
    # pure spin of i about the normal moves no contact point; spin about z slides it by ω R
    rig = PairRig(wi=(0.0, 0.0, 50.0))
    np.testing.assert_allclose(rig.dvt, (0.0, -50.0 * 1e-3, 0.0), rtol=1e-14)
    rig = PairRig(wi=(50.0, 0.0, 0.0))
    assert np.allclose(rig.dvt, 0.0, atol=1e-18)
    # approach: v_i = −1 m/s along n gives Δv_n = −1, no tangential part
    rig = PairRig(vi=(-1.0, 0.0, 0.0), vj=(0.0, 0.0, 0.0))
    assert rig.dvn == -1.0 and rig.dvt == (0.0, 0.0, 0.0)


def test_carry_rotates_a_history_with_the_normal_and_the_spin():
    # the normal turns from x to y (90° about z): a history along -y goes to +x
    h = pf.carry((0.0, -2.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), 1.0, 0.0)
    np.testing.assert_allclose(h, (2.0, 0.0, 0.0), atol=1e-15)
    # spin of 30° about an unchanged normal z rotates (1, 0, 0) to (cos 30°, sin 30°, 0)
    c, s = pf.cos_sin_small(math.radians(30.0))
    assert (c, s) == pytest.approx((math.sqrt(3) / 2, 0.5), rel=1e-15)
    h = pf.carry((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0), c, s)
    np.testing.assert_allclose(h, (math.sqrt(3) / 2, 0.5, 0.0), rtol=1e-15)
    # the small-angle series agrees with math.cos / math.sin
    for a in (1e-6, 3e-3, 9.9e-3):
        assert pf.cos_sin_small(a) == pytest.approx((math.cos(a), math.sin(a)), rel=1e-15)
    # mean spin: ½(ω_i + ω_j)·n Δt
    assert pf.mean_spin((0, 0, 10.0), (0, 0, 30.0), (0, 0, 1.0), 1e-3) == pytest.approx(
        (math.cos(0.02), math.sin(0.02)), rel=1e-15)
    assert pf.tangential_part((1.0, 2.0, 3.0), (0.0, 0.0, 1.0)) == (1.0, 2.0, 0.0)


def test_spring_and_coulomb_cap():
    assert pf.spring_increment((1.0, 0.0, 0.0), 1e6, (0.0, 2.0, 0.0), 1e-6) == (1.0, -2.0, 0.0)
    # |(3, 4, 0)| = 5 > 2.5: scaled by one half on the magnitude, direction kept
    h, clipped = pf.clip_magnitude((3.0, 4.0, 0.0), 2.5)
    assert clipped and h == pytest.approx((1.5, 2.0, 0.0), rel=1e-15)
    h, clipped = pf.clip_magnitude((3.0, 4.0, 0.0), 5.0)
    assert not clipped and h == (3.0, 4.0, 0.0)
    # a sticking spring: 0 − 1e6·0.1·1e-6 = −0.1 N, below μ F_n = 0.3·1 N
    ft, sliding = pf.frictional_spring((0.0, 0.0, 0.0), 1e6, (0.1, 0.0, 0.0), 1e-6, 1.0, 0.3)
    assert not sliding and ft == pytest.approx((-0.1, 0.0, 0.0), rel=1e-15)
    # sliding: capped at μ F_n = 0.05 N against the motion
    ft, sliding = pf.frictional_spring((0.0, 0.0, 0.0), 1e6, (0.1, 0.0, 0.0), 1e-6, 0.5, 0.1)
    assert sliding and ft == pytest.approx((-0.05, 0.0, 0.0), rel=1e-15)


def test_hertz_mindlin_force_and_stiffnesses():
    estar, gstar, rstar, ov = 20e9, 8e9, 5e-4, 1e-6
    fn, kn, kt = pf.hertz_mindlin(estar, gstar, rstar, ov)
    assert fn == pytest.approx(4 / 3 * estar * math.sqrt(rstar) * ov**1.5, rel=1e-14)
    # kn is the tangent stiffness dF/dδ (finite difference of the force)
    f2, _, _ = pf.hertz_mindlin(estar, gstar, rstar, ov * (1 + 1e-6))
    assert kn == pytest.approx((f2 - fn) / (ov * 1e-6), rel=1e-5)
    assert kt == pytest.approx(8 * gstar * math.sqrt(rstar * ov), rel=1e-14)


def test_dashpot_coefficients_give_the_restitution_of_a_linear_spring_dashpot():
    # 2γ√(m k) with γ(e): the free damped oscillator m ẍ + c ẋ + k x = 0 over the half period of
    # contact returns e = exp(−π γ/√(1 − γ²))
    m, k = 2e-5, 3e6
    for e in (0.2, 0.5, 0.9):
        g = damping_ratio(e)
        cn, ct = pf.dashpot_coefficients(g, m, k, k)
        assert cn == pytest.approx(2 * g * math.sqrt(m * k), rel=1e-15)
        assert ct == pytest.approx(2 * g * math.sqrt(2 / 7 * m * k), rel=1e-15)
        assert math.exp(-math.pi * g / math.sqrt(1 - g * g)) == pytest.approx(e, rel=1e-12)
    fd = pf.dashpot(2.0, 1.0, -3.0, (0.5, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert fd == (-0.5, 0.0, 6.0)


def test_lever_torques_of_a_tangential_force_at_the_contact_point():
    # n = x, a_i = 1 mm, a_j = 2 mm, force q = (0, 1, 0) N on i at the contact point
    ti, tj = pf.lever_torques((1.0, 0.0, 0.0), 1e-3, 2e-3, (0.0, 1.0, 0.0))
    assert ti == pytest.approx((0.0, 0.0, -1e-3), abs=1e-18)  # (−a_i n) × q
    assert tj == pytest.approx((0.0, 0.0, -2e-3), abs=1e-18)  # (a_j n) × (−q)


def test_non_local_terms_by_hand():
    # σ_b of two tensors, six components (xx, yy, zz, xy, yz, xz)
    sb = law.bond_tensor((2.0, 4.0, 6.0, 1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0, 2.0, 0.0))
    assert sb == (1.0, 2.0, 3.0, 1.0, 1.0, 0.0)
    tr, snn, lateral = law.traction(sb, (1.0, 0.0, 0.0))
    assert tr == (1.0, 1.0, 0.0) and snn == 1.0 and lateral == 5.0  # σyy + σzz
    # Poisson term: F_n = k δ − ν A (σyy + σzz)
    assert law.normal_force(1e6, 1e-6, 0.2 * 2e-4, 5e6) == pytest.approx(1.0 - 200.0, rel=1e-14)
    # extra shear: target T = −A (σ n)_t = −A (0, 1, 0); F_x = T − F_t,old, clipped to |T|
    A = 2.0
    fx = law.extra_shear(A, tr, snn, (1.0, 0.0, 0.0), (0.0, 0.5, 0.0))
    assert fx == pytest.approx((0.0, -2.0, 0.0), rel=1e-15)  # |−2.5| clipped to |T| = 2
    fx = law.extra_shear(A, tr, snn, (1.0, 0.0, 0.0), (0.0, -1.5, 0.0))
    assert fx == pytest.approx((0.0, -0.5, 0.0), rel=1e-15)  # inside the clip
    # bending and twisting: Δθ = (1, 2, 0) mrad about n = x: twist 1 mrad, bend (0, 2, 0)
    m = law.bending_twisting((0.0, 0.0, 0.0), (1e-3, 2e-3, 0.0), (1.0, 0.0, 0.0), 10.0, 4.0, 1.0)
    assert m == pytest.approx((-4e-3, -20e-3, 0.0), rel=1e-14)
