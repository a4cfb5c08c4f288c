"""Time one packing and check it against a saved one bit for bit (issue 19, item 1).

    NUMBA_NUM_THREADS=2 python benchmarks/pack_compare.py shear_specimen 161000 SAVED.npz

Packs a 200-sphere cylinder first (JIT compile / cache load, not timed), then COUNT spheres of
SHAPE (seed 0, default parameters; the cylinder Ø100 × 200 mm), and prints the wall time, the
FIRE steps, the neighbour-list rebuilds and whether x and r equal SAVED.npz's ``x`` and ``r``
exactly (a file of ``nldem.packing.cached_pack``'s cache, or one this script's caller saved).
Run two checkouts in turn (PYTHONPATH=OTHER/src) for a before/after timing.
"""
import sys
import time

import numpy as np

from nldem.packing import make_shape, pack

PARAMS = {"cylinder": dict(diameter=0.1, height=0.2), "shear_specimen": {}}


def main(argv=None):
    shape, n, ref = (argv or sys.argv[1:])[:3]
    n = int(n)
    pack(make_shape("cylinder", diameter=0.03, height=0.06), 200, seed=0)
    t = time.perf_counter()
    p = pack(make_shape(shape, **PARAMS.get(shape, {})), n, seed=0)
    dt = time.perf_counter() - t
    d = np.load(ref)
    same = bool(np.array_equal(d["x"], p.x) and np.array_equal(d["r"], p.r))
    print(f"{shape} {n}: {dt:.2f} s, steps {p.report['steps']}, rebuilds {p.report['neighbour_rebuilds']}, "
          f"identical to {ref.split('/')[-1]}: {same}", flush=True)


if __name__ == "__main__":
    main()
