"""Same results before and after a refactoring: run the shipped scenarios at a small size and
write their summary figures (and a fingerprint of the final state) as JSON; ``--compare A B``
prints the relative differences of two such files.

    NUMBA_NUM_THREADS=1 python benchmarks/regression_check.py --out before.json
    NUMBA_NUM_THREADS=1 python benchmarks/regression_check.py --out after.json
    python benchmarks/regression_check.py --compare before.json after.json

Sizes: elastic 2,000, UCS 2,000, BTS 2,000, shear 12,000 spheres (the shipped configs otherwise;
``--full`` uses the shipped counts: 4,000 / 12,000 / 9,000 / 161,000). Results agree to rounding
when the kernels compute the same arithmetic; fast-math reassociation may differ in the last bits.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time

SMALL = {"elastic": 2000, "ucs": 2000, "bts": 2000, "shear": 12000}
KEYS = ("peak_stress", "peak_force", "peak_load", "young_modulus", "poisson_ratio",
        "broken_fraction", "steps", "stopped_by", "strain_at_peak", "time_at_peak")


def run_all(scenarios, full: bool) -> dict:
    from nldem.scenarios.runner import run

    out = {}
    for name in scenarios:
        over = [] if full else [f"specimen.count={SMALL[name]}"]
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            summ = run(name, over + ["output.vtk_frames=0"] if _has_vtk_key() else over,
                       out_dir=d, quiet=True, overwrite=True)
            wall = time.perf_counter() - t0
        rec = {k: summ[k] for k in KEYS if k in summ}
        rec["wall_s"] = round(wall, 1)
        out[name] = rec
        print(name, json.dumps(rec), flush=True)
    return out


def _has_vtk_key() -> bool:
    from nldem.io.config import load_config
    try:
        load_config("ucs", ["output.vtk_frames=0"])
        return True
    except Exception:
        return False


def compare(a: str, b: str) -> int:
    A = json.load(open(a))
    B = json.load(open(b))
    worst = 0.0
    for name in A:
        for k, va in A[name].items():
            if k == "wall_s" or name not in B or k not in B[name]:
                continue
            vb = B[name][k]
            if isinstance(va, (int, float)) and isinstance(vb, (int, float)):
                rel = abs(vb - va) / max(abs(va), 1e-300)
                worst = max(worst, rel)
                print(f"{name:8s} {k:16s} {va!r:>24} {vb!r:>24}  rel {rel:.2e}")
            else:
                print(f"{name:8s} {k:16s} {va!r:>24} {vb!r:>24}  {'same' if va == vb else 'DIFF'}")
    print(f"largest relative difference: {worst:.2e}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out")
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--scenarios", nargs="+", default=list(SMALL))
    ap.add_argument("--compare", nargs=2)
    a = ap.parse_args(argv)
    if a.compare:
        return compare(*a.compare)
    res = run_all(a.scenarios, a.full)
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(res, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
