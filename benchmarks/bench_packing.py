"""Packing benchmark: time and quality of cylinder / shear specimen packings; prints JSON.

    NUMBA_NUM_THREADS=2 python benchmarks/bench_packing.py                 # 12,000 spheres
    python benchmarks/bench_packing.py --counts 2000 12000 161000 --shapes cylinder shear_specimen
    python benchmarks/bench_packing.py --counts 161000 --shapes shear_specimen --compare SAVED.npz

Each case: warm-up packs (JIT compile / cache load of the serial and the parallel kernels, not
timed), then the timed pack. Prints one
JSON object: {"cases": [{shape, count, seconds, threads, report...}], ...}. --compare SAVED.npz
(one shape and count only; a file of ``nldem.packing.cached_pack``'s cache): each case also says
whether its x and r equal SAVED's bit for bit ("identical"), for before/after timings of two
checkouts (PYTHONPATH=OTHER/src) that must give the same packing.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time

KEYS = ("solid_fraction", "mean_bonds", "floater_fraction", "floater_fraction_interior", "floater_fraction_surface",
        "surface_fraction", "max_overlap_rel", "fabric_anisotropy", "shrunk_for_overlap",
        "face_flatness", "tol_rel_for_mean_bonds_9", "boring_intrusion_rel", "ligament_particles",
        "boundary_violation_rel", "steps", "neighbour_rebuilds", "inflated_floaters", "jammed")


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--counts", type=int, nargs="+", default=[12000])
    ap.add_argument("--shapes", nargs="+", default=["cylinder", "shear_specimen"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="also write the JSON here")
    ap.add_argument("--compare", help="a saved packing (.npz with x, r) to compare with bit for bit")
    a = ap.parse_args(argv)
    if a.compare and len(a.counts) * len(a.shapes) != 1:
        ap.error("--compare needs one shape and one count")

    import numba

    from nldem.packing import make_shape, pack

    params = {"cylinder": dict(diameter=0.1, height=0.2), "shear_specimen": {},
              "box": dict(size=(0.022, 0.022, 0.044))}
    t = time.perf_counter()  # both kernel builds: serial (200 spheres) and parallel (PAR_MIN up)
    from nldem.packing._kernels import PAR_MIN
    for n in (200, max(PAR_MIN, 200)):
        pack(make_shape("cylinder", diameter=0.03, height=0.06), n, seed=0)
    warm = time.perf_counter() - t
    cases = []
    for shape_name in a.shapes:
        shape = make_shape(shape_name, **params.get(shape_name, {}))
        for n in a.counts:
            t = time.perf_counter()
            p = pack(shape, n, seed=a.seed)
            dt = time.perf_counter() - t
            case = {"shape": shape_name, "count": n, "seconds": round(dt, 2)}
            case.update({k: p.report.get(k) for k in KEYS})
            if a.compare:
                import numpy as np

                ref = np.load(a.compare)
                case["identical"] = bool(np.array_equal(ref["x"], p.x) and np.array_equal(ref["r"], p.r))
            cases.append(case)
            print(json.dumps(case), flush=True, file=__import__("sys").stderr)
    res = {"benchmark": "packing", "threads": numba.get_num_threads(), "cpu_count": os.cpu_count(),
           "machine": platform.processor() or platform.machine(), "warmup_s": round(warm, 2), "cases": cases}
    text = json.dumps(res, indent=1)
    print(text)
    if a.out:
        with open(a.out, "w") as fh:
            fh.write(text)


if __name__ == "__main__":
    main()
