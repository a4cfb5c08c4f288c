"""What moves the UCS peak (issue 5): one setting changed at a time against the defaults, at a
small size, for several packing seeds. Prints a markdown table (mean peak per variant and its
change against the baseline) and, last, one JSON line.

    python benchmarks/sensitivity.py                          # 2,000 spheres, 0.2 m/s, seeds 0 1
    python benchmarks/sensitivity.py --count 4000 --seeds 0 1 2 --jobs 2 --threads 1

Each run keeps its output folder under ``--out`` and is not repeated when its complete
``summary.json`` is already there.
"""
from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scenarios_table import run_one  # noqa: E402

MC = ["failure.surface=mohr_coulomb", "failure.cohesion=14.5e6", "failure.friction_angle=60"]
VARIANTS = {
    "baseline": [],
    "broken bonds keep the Poisson term": ["contact.broken_poisson=true"],
    "symmetrisation max_magnitude": ["bonds.symmetrisation=max_magnitude"],
    "paper areas (no volume rescale)": ["bonds.area=paper"],
    "no bond moments": ["bonds.moments=false"],
    "shear-term couple on": ["bonds.shear_torque=true"],
    "restitution 0.5 (less damping)": ["contact.restitution=0.5"],
    "safety factor 0.5": ["solver.safety_factor=0.5"],
    "loading 0.05 m/s (paper rate)": ["loading.velocity=0.05"],
    "radius ratio 1.5 (narrower sizes)": ["specimen.radius_ratio=1.5"],
    "Mohr-Coulomb c=14.5 MPa, phi=60": MC,
    "Mohr-Coulomb, radius ratio 1.5": MC + ["specimen.radius_ratio=1.5"],
}


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name.lower()).strip("_")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=2000)
    ap.add_argument("--velocity", type=float, default=0.2)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "runs" / "sensitivity")
    a = ap.parse_args(argv)
    base = [f"specimen.count={a.count}", f"loading.velocity={a.velocity}", "output.vtk_frames=0",
            "failure.surface=rankine"]
    keys = [(v, s) for v in a.variants for s in a.seeds]
    with ThreadPoolExecutor(max_workers=a.jobs) as pool:
        futs = {k: pool.submit(run_one, "ucs", a.out / f"{_slug(k[0])}_s{k[1]}",
                               base + [f"specimen.seed={k[1]}"] + VARIANTS[k[0]], a.threads)
                for k in keys}
        res = {k: futs[k].result() for k in keys}
    rows = []
    for v in a.variants:
        peaks = [res[(v, s)].get("peak_stress") for s in a.seeds]
        es = [res[(v, s)].get("young_modulus") for s in a.seeds]
        ok = [p for p in peaks if p is not None]
        rows.append({"variant": v, "overrides": VARIANTS[v], "peaks": peaks, "young_moduli": es,
                     "mean_peak": sum(ok) / len(ok) if ok else None})
    b = rows[0]["mean_peak"] if a.variants[0] == "baseline" else None
    print(f"UCS, {a.count} spheres, {a.velocity} m/s, seeds {a.seeds} (Rankine 6 MPa unless stated)\n")
    print("| variant | overrides | peak per seed [MPa] | mean [MPa] | vs baseline | E per seed [GPa] |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        pk = ", ".join(f"{p / 1e6:.1f}" if p else "failed" for p in r["peaks"])
        ee = ", ".join(f"{e / 1e9:.1f}" if e else "–" for e in r["young_moduli"])
        mean = f"{r['mean_peak'] / 1e6:.1f}" if r["mean_peak"] else "–"
        rel = f"{(r['mean_peak'] / b - 1) * 100:+.1f}%" if b and r["mean_peak"] else ""
        print(f"| {r['variant']} | `{' '.join(r['overrides'])}` | {pk} | {mean} | {rel} | {ee} |")
    print(json.dumps({"count": a.count, "velocity": a.velocity, "seeds": a.seeds, "rows": rows}))


if __name__ == "__main__":
    main()
