"""The time step's stability limit, measured: run a scenario for a fixed number of steps at time
steps S × the critical estimate min √(m*/k_n) and report which S stay stable.

    NUMBA_NUM_THREADS=1 python benchmarks/stability_limit.py [--count 12000] [--steps 2000]
        [--factors 0.85 0.9 0.95 1.0 1.05 1.1 1.2] [--scenario ucs] [--set KEY=VALUE ...]

A run is unstable when nldem's monitor stops it (NaN, a particle thrown out, kinetic energy above
the work done); the step where that happened is printed. Stability does not depend on the load,
so the default runs the scenario's first steps only. S is passed as ``solver.time_step`` (so S > 1
is allowed) with ``solver.unstable_retries=0``. Each line also gives the summary's energy-balance
error and the last kinetic energy: near the limit the kinetic energy of the leapfrog reading
(½ m v·v⁺) turns negative before the monitor trips, a sign of an oscillation at the step's
Nyquist frequency. A report, not a timing: other jobs may run beside it.

It also prints, after 20 steps at the scenario's own time step, the particles' damping numbers
a = Δt g/m (g the Gershgorin bound of the damping matrix D_i, as in the integrator) and the inertia
the implicit part adds to accelerating motion, Δt θ g/m with θ = max(0, 1 − a_lim/a), for the
explicit damping limits a_lim of ``--limits``.
"""
from __future__ import annotations

import argparse
import re
import tempfile
from pathlib import Path


def measure(scenario: str, count: int, steps: int, factors, extra=()) -> list[dict]:
    from nldem.errors import InstabilityError
    from nldem.io.config import load_config
    from nldem.scenarios.runner import build, run

    base = [f"specimen.count={count}", "output.vtk_frames=0", "output.plot=false",
            "output.progress=false", f"solver.max_steps={steps}", "solver.unstable_retries=0",
            *extra]
    _, _, ex = build(load_config(scenario, base))
    crit = ex["critical_time_step"]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, s in enumerate(factors):
            row = {"factor": s, "time_step": s * crit}
            try:
                summary = run(scenario, base + [f"solver.time_step={s * crit!r}"],
                              out_dir=Path(tmp) / f"s{k}", quiet=True)
                row.update(stable=True, steps=summary["steps"],
                           energy_balance_error=summary.get("energy_balance_error"),
                           kinetic=summary.get("energy_kinetic"))
            except InstabilityError as err:
                m = re.search(r"step (\d+)", str(err))
                row.update(stable=False, steps=int(m.group(1)) if m else None,
                           reason=str(err).split(":")[0])
            rows.append(row)
    return rows


def damping_numbers(scenario: str, count: int, limits, extra=()) -> dict:
    """Percentiles (5, 25, 50, 75, 95, 100) of a = Δt g/m and, per a_lim, of Δt θ g/m."""
    import numpy as np

    from nldem.io.config import load_config
    from nldem.scenarios.runner import build

    _, sim, _ = build(load_config(scenario, [f"specimen.count={count}", *extra]))
    sim.run(20)
    d = sim.p.dmat
    g = np.max([np.abs(d[:, 0]) + np.abs(d[:, 3]) + np.abs(d[:, 5]),
                np.abs(d[:, 1]) + np.abs(d[:, 3]) + np.abs(d[:, 4]),
                np.abs(d[:, 2]) + np.abs(d[:, 5]) + np.abs(d[:, 4])], axis=0)
    a = sim.dt * g / sim.p.m
    q = [5, 25, 50, 75, 95, 100]
    out = {"a": np.percentile(a, q)}
    for lim in limits:
        theta = np.where(a <= lim, 0.0, 1.0 - lim / np.maximum(a, 1e-300))
        out[lim] = np.percentile(theta * a, q)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="ucs")
    ap.add_argument("--count", type=int, default=12000)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--factors", type=float, nargs="+",
                    default=[0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.2])
    ap.add_argument("--set", dest="extra", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--limits", type=float, nargs="+", default=[0.5, 0.1])
    a = ap.parse_args(argv)
    nums = damping_numbers(a.scenario, a.count, a.limits, a.extra)
    print("percentiles 5, 25, 50, 75, 95, 100 at the scenario's time step:")
    print("  damping number a = dt g/m:", " ".join(f"{v:.3f}" for v in nums["a"]))
    for lim in a.limits:
        print(f"  added inertia dt theta g/m at a_lim = {lim}:",
              " ".join(f"{v:.3f}" for v in nums[lim]))
    print(f"{a.scenario}, {a.count} spheres, {a.steps} steps; S × min √(m*/k_n)")
    for r in measure(a.scenario, a.count, a.steps, a.factors, a.extra):
        if r["stable"]:
            print(f"  S = {r['factor']:.3f}: stable for {r['steps']} steps "
                  f"(energy balance error {r['energy_balance_error']:.2e} J, "
                  f"kinetic {r['kinetic']:.3g} J)")
        else:
            print(f"  S = {r['factor']:.3f}: unstable at step {r['steps']} ({r['reason']})")


if __name__ == "__main__":
    main()
