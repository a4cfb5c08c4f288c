"""The compiled FIRE step loop (issue 19: packing speed) gives the packings of the Python loop bit for bit.

packing._kernels.fire_loop runs the compress / grow / minimise / finish steps of generator._Relax
for shapes with a compiled SDF; NLDEM_PACKING_PYTHON_LOOP=1 forces the Python loop (forces() +
move() per step), the reference. Positions, radii, step and rebuild counts must be equal exactly.
"""
import numpy as np
import pytest

from nldem.packing import _kernels as K
from nldem.packing import generator, make_shape, pack

CASES = [
    ("cylinder", dict(diameter=0.05, height=0.1), 1500, dict(seed=3)),
    ("box", dict(size=(0.022, 0.022, 0.044)), 600, dict(seed=1)),
    ("shear_specimen", {}, 600, dict(seed=2)),
    ("cylinder", dict(diameter=0.04, height=0.08), 2200, dict(seed=0, r_min=0.0012, r_max=0.0024)),  # grow
]


def _pack_both(monkeypatch, name, sp, count, kw):
    shape = make_shape(name, **sp)
    with monkeypatch.context() as m:  # compiled: the per-step Python methods must not run
        m.delenv(generator.PYTHON_LOOP_ENV, raising=False)

        def refuse(*a, **k):
            raise AssertionError("Python step loop used")

        m.setattr(generator._Relax, "forces", refuse)
        a = pack(shape, count, **kw)
    with monkeypatch.context() as m:
        m.setenv(generator.PYTHON_LOOP_ENV, "1")
        b = pack(shape, count, **kw)
    return a, b


@pytest.mark.parametrize("name,sp,count,kw", CASES, ids=["cylinder1500", "box600", "shear600", "cylinder_abs"])
def test_compiled_loop_gives_the_python_loops_packing_bit_for_bit(monkeypatch, name, sp, count, kw):
    a, b = _pack_both(monkeypatch, name, sp, count, kw)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.r, b.r)
    for key in ("steps", "neighbour_rebuilds", "inflated_floaters", "shrunk_for_overlap", "jammed",
                "final_mean_overlap_rel"):
        assert a.report[key] == b.report[key], key


def test_user_sdf_and_tilted_faces_keep_the_python_loop():
    sh = make_shape("cylinder", diameter=0.03, height=0.06)
    walls = generator._Walls(sh, 0.001)
    x = np.random.default_rng(0).random((50, 3))
    st = generator._Relax(x.copy(), np.ones(50), 0.3, walls, 0.4)
    assert st._use_compiled()
    st.pins = [(np.arange(3), np.array([0.0, 0.0, -1.0]), 1.0)]
    assert st._use_compiled()
    st.pins = [(np.arange(3), np.array([0.0, 0.6, 0.8]), 1.0)]  # x.n not exact: summation order matters
    assert not st._use_compiled()
    plain = make_shape("cylinder", diameter=0.03, height=0.06)
    plain.sdf_point = None  # a user SDF without a compiled form
    assert not generator._Relax(x.copy(), np.ones(50), 0.3, generator._Walls(plain, 0.001), 0.4)._use_compiled()


@pytest.mark.parametrize("kernel", [K._pair_forces_ser, K._pair_forces_par])
def test_branch_free_pair_kernel_equals_the_branchy_form(kernel):
    from nldem.neighbors import neighbour_list

    rng = np.random.default_rng(4)
    n = 3000
    x = rng.random((n, 3)) * 14.0
    r = 0.7 + 0.6 * rng.random(n)
    start, nbr = neighbour_list(x, r, 0.4, half=False)
    x[7] = x[nbr[start[7]]]  # a coincident pair: the +-x push of the branchy form
    out = [np.zeros((n, 3)), np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64)]
    kernel(x, r, start, nbr, *out)
    ref = [np.zeros((n, 3)), np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64)]
    for i in range(n):
        fx, fy, fz, om, osum, nc = K._pair_forces_one(i, x, r, start, nbr)
        ref[0][i] = fx, fy, fz
        ref[1][i], ref[2][i], ref[3][i] = om, osum, nc
    assert ref[3].sum() > n  # many contacts
    assert all(np.array_equal(a, b) for a, b in zip(out, ref))
