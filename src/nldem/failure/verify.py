"""A quick self-check for a surface's bound, for authors of user surfaces (and the tests)."""
from __future__ import annotations

import numpy as np

from nldem.failure.surface import YieldSurface


def verify_bound(surface: YieldSurface, n: int = 20000, scale: float = 1e7,
                 seed: int = 0) -> float:
    """Sample ``n`` random symmetric tensors (component scale ``scale`` Pa, random mean stress
    and shape, some with repeated eigenvalues) and assert that ``bound >= f`` for each.

    Returns the fraction of samples where the bound proved f < 0 (the eigenvalues it would
    save). Raises AssertionError with the first counter-example.
    """
    rng = np.random.default_rng(seed)
    skipped = 0
    for k in range(n):
        a = rng.normal(size=(3, 3))
        a = 0.5 * (a + a.T)
        if k % 4 == 1:  # a double eigenvalue
            w, v = np.linalg.eigh(a)
            w[1] = w[0 if k % 8 == 1 else 2]
            a = (v * w) @ v.T
        a = (a + rng.normal() * 2.0 * np.eye(3)) * scale * 10.0 ** rng.uniform(-1.5, 1.0)
        f = surface.of_tensor(a)
        b = surface.bound_of_tensor(a)
        if not b >= f:
            raise AssertionError(f"surface {surface.name!r}: bound {b!r} < f {f!r} for the tensor "
                                 f"{a.tolist()!r}")
        skipped += b < 0.0
    return skipped / n
