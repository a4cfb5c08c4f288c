"""Where the UCS strength of the method comes from: the scatter of the bond stress tensors.

A UCS specimen is loaded without failure into the elastic range (a few MPa); the response is
linear, so every bond tensor σ_b scales with the plate stress S. For each bond this gives the plate
stress S_b at which its yield function would reach zero: Rankine S_b = σ_R·S/σ1_b (σ1_b > 0),
Mohr–Coulomb S_b = 2c cosφ·S / ((σ1 − σ3) + (σ1 + σ3) sinφ). A homogeneous continuum would give
Rankine: never (σ1 = 0 in uniaxial compression), Mohr–Coulomb: 2c cosφ/(1 − sinφ) = 108 MPa. The
quantiles of S_b (the plate stress at which the first 0.1%, 1%, 10% of the bonds would break
without redistribution) show how much of the strength is set by the local scatter.

    python benchmarks/bond_scatter.py [--count 12000] [--seed 0] [--strain 1e-4]

Prints a markdown table and, last, one JSON line.
"""
from __future__ import annotations

import argparse
import json
import math

import numpy as np

from nldem.failure import bond_principal_stresses
from nldem.io.config import load_config
from nldem.scenarios.runner import build


def onset_stresses(s1, s3, sigma_r, c, phi_deg):
    """Plate-stress magnitude per unit |S| at which each bond reaches Rankine / Mohr–Coulomb."""
    phi = math.radians(phi_deg)
    with np.errstate(divide="ignore", invalid="ignore"):
        rk = np.where(s1 > 0, sigma_r / s1, np.inf)
        den = (s1 - s3) + (s1 + s3) * math.sin(phi)
        mc = np.where(den > 0, 2 * c * math.cos(phi) / den, np.inf)
    return rk, mc


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=12000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--strain", type=float, default=1e-4, help="axial strain of the snapshot")
    ap.add_argument("--set", dest="extra", action="append", default=[], metavar="KEY=VALUE")
    a = ap.parse_args(argv)
    cfg = load_config("ucs", [f"specimen.count={a.count}", f"specimen.seed={a.seed}",
                              "failure.surface=none"] + a.extra)
    scen, sim, _ = build(cfg)
    while scen.strain(sim) < a.strain:
        sim.run(50)
    # hold the plates for a few hundred steps so that the loading wave has settled
    v = sim.walls.velocity.copy()
    sim.walls.velocity[:] = 0.0
    sim.run(int(3 * 0.2 / 4000.0 / sim.dt) + 200)
    sim.walls.velocity[:] = v
    plate = scen.load(sim)  # compression positive [Pa]
    ps = bond_principal_stresses(sim.b.i, sim.b.j, sim.p.sigma)
    s1, s3 = ps[:, 0] / plate, ps[:, 2] / plate  # per unit plate stress
    f = cfg["failure"]
    rk, mc = onset_stresses(s1, s3, f["tensile_strength"], f["cohesion"], f["friction_angle"])
    qs = [0.001, 0.01, 0.05, 0.1, 0.5]
    out = {"count": sim.p.n, "seed": a.seed, "plate_stress": plate, "strain": scen.strain(sim),
           "mean_s1_over_S": float(np.mean(s1)), "std_s1_over_S": float(np.std(s1)),
           "mean_s3_over_S": float(np.mean(s3)), "std_s3_over_S": float(np.std(s3)),
           "rankine_quantiles": {q: float(np.quantile(rk, q)) for q in qs},
           "mohr_coulomb_quantiles": {q: float(np.quantile(mc, q)) for q in qs},
           "homogeneous_mohr_coulomb": 2 * f["cohesion"] * math.cos(math.radians(f["friction_angle"]))
           / (1 - math.sin(math.radians(f["friction_angle"])))}
    print(f"UCS snapshot, {sim.p.n} spheres, seed {a.seed}, plate stress {plate / 1e6:.2f} MPa "
          f"(strain {out['strain']:.2e}); per unit plate stress: σ1_b {out['mean_s1_over_S']:.3f} ± "
          f"{out['std_s1_over_S']:.3f}, σ3_b {out['mean_s3_over_S']:.3f} ± {out['std_s3_over_S']:.3f}\n")
    print("| fraction of bonds reached | Rankine σ_R = 6 MPa: plate stress [MPa] | "
          "Mohr–Coulomb c = 14.5 MPa, φ = 60°: plate stress [MPa] |")
    print("|---|---|---|")
    for q in qs:
        print(f"| {q:.1%} | {out['rankine_quantiles'][q] / 1e6:.1f} | {out['mohr_coulomb_quantiles'][q] / 1e6:.1f} |")
    print(f"| homogeneous continuum | ∞ | {out['homogeneous_mohr_coulomb'] / 1e6:.1f} |")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
