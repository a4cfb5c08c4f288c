"""A user yield surface for nldem: generalised Hoek-Brown (rock), registered as "hoek_brown".

Use it from a config (paths are relative to the current directory)::

    [failure]
    surface = "hoek_brown"
    module = "docs/examples/my_surface.py"
    params = { sigma_ci = 50e6, mb = 10.0, s = 1.0, a = 0.5 }

or from Python: ``import my_surface`` (or ``nldem.failure.load_surface_module(path)``), then
``get_surface("hoek_brown", {"params": {...}})``. Run this file to see a small demonstration.

Hoek-Brown with compression positive reads sigma1' = sigma3' + sigma_ci (mb sigma3'/sigma_ci + s)^a.
nldem's stresses are positive in tension (s1 >= s2 >= s3), so sigma1' = -s3, sigma3' = -s1 and

    f = (s1 - s3) - sigma_ci (s - mb s1 / sigma_ci)^a          (f >= 0 breaks)

Beyond the tensile limit s1 >= s sigma_ci / mb the bracket is negative: the bond breaks, and f is
continued as (s1 - s3) + (s1 - s sigma_ci/mb) >= 0. Uniaxial compressive strength: sigma_ci s^a.
"""
import math

import numpy as np
from numba import njit

from nldem.failure import SLACK, YieldSurface, mean_and_p, register_surface, s1_s3_bounds


@njit(cache=True)
def hoek_brown_f(s1, s2, s3, p):
    sci, mb, s, a = p[0], p[1], p[2], p[3]
    arg = s - mb * s1 / sci
    if arg <= 0.0:  # past the tensile limit
        return (s1 - s3) + (s1 - s * sci / mb)
    return (s1 - s3) - sci * arg ** a


@njit(cache=True)
def hoek_brown_bound(sxx, syy, szz, sxy, syz, sxz, p):
    """Optional, cheap upper bound of f without eigenvalues (bound < 0 => f < 0, skip the
    eigenvalues). s1 - s3 <= 2 sqrt(3) p_dev, and the strength term decreases with s1, so it is
    smallest at the upper bound U of s1."""
    sci, mb, s, a = p[0], p[1], p[2], p[3]
    q, pd = mean_and_p(sxx, syy, szz, sxy, syz, sxz)
    hi, lo, scale = s1_s3_bounds(sxx, syy, szz, sxy, syz, sxz)
    arg = s - mb * hi / sci
    if arg <= 0.0:
        return math.inf  # cannot exclude breaking: evaluate f
    return min(2.0 * math.sqrt(3.0) * pd, hi - lo) - sci * arg ** a + SLACK * 4.0 * (scale + sci)


def make_hoek_brown(cfg):
    """cfg: the [failure] table's parameters (plain keys or failure.params.*); cfg.number
    validates and raises a ConfigError naming the key."""
    sci = cfg.number("sigma_ci", gt=0.0, unit="Pa")
    mb = cfg.number("mb", gt=0.0)
    s = cfg.number("s", gt=0.0, le=1.0)
    a = cfg.number("a", default=0.5, gt=0.0, lt=1.0)
    return YieldSurface("hoek_brown", ("sigma_ci", "mb", "s", "a"), np.array([sci, mb, s, a]),
                        hoek_brown_f, hoek_brown_bound)


register_surface("hoek_brown", make_hoek_brown)


if __name__ == "__main__":
    from nldem.failure import check_bonds, get_surface

    surface = get_surface("hoek_brown", {"params": {"sigma_ci": 50e6, "mb": 10.0, "s": 1.0}})
    print(surface)
    # two particles under uniaxial compression, one bond between them
    sigma = np.zeros((2, 3, 3))
    for stress in (-40e6, -60e6):
        sigma[:, 2, 2] = stress
        intact = np.ones(1, dtype=np.int64)
        broken = check_bonds(np.array([0]), np.array([1]), intact, sigma, surface)
        print(f"uniaxial {stress / 1e6:.0f} MPa: f = {surface(0.0, 0.0, stress) / 1e6:+.1f} MPa,"
              f" broken bonds {broken.tolist()}")
