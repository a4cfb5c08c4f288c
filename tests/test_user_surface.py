"""User-defined yield surfaces: the worked example in docs/examples/my_surface.py, registration
rules, and parameters from the [failure] table."""
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numba import njit

from nldem.errors import ConfigError
from nldem.failure import (YieldSurface, available_surfaces, check_bonds, check_bonds_reference,
                           check_bonds_values, check_bonds_values_reference, get_surface,
                           load_surface_module, register_surface, unregister_surface,
                           verify_bound)

EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "my_surface.py"
HB = {"sigma_ci": 50e6, "mb": 10.0, "s": 1.0, "a": 0.5}


@pytest.fixture(scope="module")
def example():
    return load_surface_module(str(EXAMPLE))


def test_example_runs_as_a_script(tmp_path):
    # A process of its own with its own numba cache: numba keys cached functions by file, not by
    # module name, so an entry compiled when nldem loaded the file as nldem_user_surface_my_surface
    # (the fixture above, another worker) cannot be loaded by a run as __main__.
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    out = subprocess.run([sys.executable, str(EXAMPLE)], env=env, capture_output=True, text=True,
                         check=True).stdout
    assert "hoek_brown" in out and "broken bonds [0]" in out


def test_example_registers_and_is_selected_by_name(example):
    assert "hoek_brown" in available_surfaces()
    s = get_surface("hoek_brown", {"surface": "hoek_brown", "params": HB})
    assert s.name == "hoek_brown"
    # uniaxial compressive strength sigma_ci * s^a = 50 MPa
    assert s(0.0, 0.0, -50e6) == pytest.approx(0.0, abs=1e-6)
    assert s(0.0, 0.0, -49e6) < 0.0 < s(0.0, 0.0, -51e6)
    # past the tensile limit s * sigma_ci / mb = 5 MPa the bond breaks
    assert s(5.01e6, 0.0, 0.0) > 0.0


def test_example_breaks_bonds_through_check_bonds(example):
    s = get_surface({"surface": "hoek_brown", "params": HB})
    rng = np.random.default_rng(11)
    n, nb = 200, 800
    sig = rng.normal(size=(n, 3, 3)) * 2e7 - 2e7 * np.eye(3)
    sig = 0.5 * (sig + sig.transpose(0, 2, 1))
    bi, bj = rng.integers(0, n, nb), rng.integers(0, n, nb)
    intact = np.ones(nb, dtype=np.int64)
    ref_intact = intact.copy()
    fref = check_bonds_values_reference(bi, bj, intact, sig, s)
    np.testing.assert_allclose(check_bonds_values(bi, bj, intact, sig, s), fref, atol=1e-6)
    got = check_bonds(bi, bj, intact, sig, s)
    ref = check_bonds_reference(bi, bj, ref_intact, sig, s)
    assert 0 < got.size < nb
    assert got.tolist() == ref.tolist()
    assert np.array_equal(intact, ref_intact)


def test_example_loaded_from_the_failure_table():
    """failure.module names the user file; failure.surface selects it; plain keys work too."""
    table = {"surface": "hoek_brown", "module": str(EXAMPLE), **HB, "tensile_strength": 1.0}
    s = get_surface(table)
    assert s.name == "hoek_brown"
    assert list(s.params) == [50e6, 10.0, 1.0, 0.5]
    # params sub-table wins over plain keys
    s2 = get_surface({**table, "params": {"mb": 20.0}})
    assert s2.params[1] == 20.0


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6), st.floats(5, 8.5),
       st.floats(-1.0, 0.3))
def test_example_bound_is_an_upper_bound(example, comps, exponent, mean):
    s = get_surface("hoek_brown", {"params": HB})
    a = np.array([[comps[0], comps[3], comps[5]],
                  [comps[3], comps[1], comps[4]],
                  [comps[5], comps[4], comps[2]]])
    a = (a + mean * np.eye(3)) * 10.0 ** exponent
    assert s.bound_of_tensor(a) >= s.of_tensor(a)


def test_verify_bound_helper(example):
    s = get_surface("hoek_brown", {"params": HB})
    assert 0.0 < verify_bound(s, n=2000) < 1.0

    @njit
    def wrong_bound(sxx, syy, szz, sxy, syz, sxz, p):
        return -1.0  # claims nothing ever breaks

    bad = YieldSurface("bad_bound", s.param_names, s.params, s.fn, wrong_bound)
    with pytest.raises(AssertionError, match="bound"):
        verify_bound(bad, n=2000)


def test_example_bad_parameter_names_the_key(example):
    with pytest.raises(ConfigError, match=r"failure\.params\.mb.*-1"):
        get_surface("hoek_brown", {"params": {**HB, "mb": -1.0}})
    with pytest.raises(ConfigError, match=r"failure\.sigma_ci"):
        get_surface("hoek_brown", {"mb": 10.0, "s": 1.0})
    with pytest.raises(ConfigError, match=r"failure\.module"):
        get_surface({"surface": "hoek_brown", "module": "no/such/file.py"})


def test_minimal_user_surface_with_lambda_factory():
    """The shortest form from the docs: a plain jitted function and a lambda factory reading
    the [failure] table like a dict; no bound (always evaluated)."""

    @njit
    def von_mises(s1, s2, s3, p):
        return math.sqrt(0.5 * ((s1 - s2) ** 2 + (s2 - s3) ** 2 + (s3 - s1) ** 2)) - p[0]

    register_surface("test_von_mises", lambda cfg: YieldSurface(
        "test_von_mises", ("yield_stress",), np.array([float(cfg["yield_stress"])]), von_mises))
    try:
        s = get_surface({"surface": "test_von_mises", "yield_stress": 10e6})
        sig = np.zeros((3, 3, 3))
        sig[1] = np.diag([-9e6, 0.0, 0.0]) * 2  # bond 0-1 mean: 9 MPa uniaxial: holds
        sig[2] = np.diag([-11e6, 0.0, 0.0]) * 2  # bond 0-2 mean: 11 MPa: breaks
        intact = np.ones(2, dtype=np.int64)
        assert check_bonds(np.array([0, 0]), np.array([1, 2]), intact, sig, s).tolist() == [1]
        # a missing key read as cfg[...] is a ConfigError naming it
        with pytest.raises(ConfigError, match=r"failure\.yield_stress"):
            get_surface({"surface": "test_von_mises"})
        # a value the factory cannot convert is a ConfigError too
        with pytest.raises(ConfigError, match="test_von_mises"):
            get_surface({"surface": "test_von_mises", "yield_stress": "high"})
    finally:
        unregister_surface("test_von_mises")
    assert "test_von_mises" not in available_surfaces()


def test_plain_python_function_is_jitted():
    def tresca(s1, s2, s3, p):
        return (s1 - s3) - p[0]

    s = YieldSurface("tresca", ("limit",), [2e6], tresca)
    s.compile()
    sig = np.zeros((2, 3, 3))
    sig[0] = np.diag([3e6, 0.0, 0.0])
    intact = np.ones(1, dtype=np.int64)
    # bond mean: 1.5 MPa uniaxial < 2 MPa
    assert check_bonds(np.array([0]), np.array([1]), intact, sig, s).size == 0
    sig[1] = sig[0]
    assert check_bonds(np.array([0]), np.array([1]), intact, sig, s).tolist() == [0]


def test_registration_rules():
    with pytest.raises(ValueError, match="built-in"):
        register_surface("rankine", lambda cfg: None)
    register_surface("test_bad_factory", lambda cfg: 42)
    try:
        with pytest.raises(TypeError, match="YieldSurface"):
            get_surface("test_bad_factory", {})
    finally:
        unregister_surface("test_bad_factory")
    with pytest.raises(ValueError):
        YieldSurface("x", ("a", "b"), [1.0], lambda s1, s2, s3, p: 0.0)


def test_wrong_signature_is_reported():
    @njit
    def needs_four(s1, s2, s3, s4, p):
        return 0.0

    s = YieldSurface("bad", ("a",), [1.0], needs_four)
    with pytest.raises(TypeError, match="fn must compile"):
        s.compile()
