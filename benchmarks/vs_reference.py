"""Side-by-side UCS benchmark: nldem vs the reference implementation (Kratos DEMApplication 10.4.4).

    python benchmarks/vs_reference.py                 # 2,000 spheres, 1 and 2 threads, ~10 min
    python benchmarks/vs_reference.py --quick         # short check, 1 thread, ~2 min
    python benchmarks/vs_reference.py --threads 2 --count 4000 --time 1e-4

The reference is installed into its own virtual environment (``benchmarks/.venv-kratos``, created
on first use with ``pip install kratosmultiphysics==10.4.4 kratosdemapplication==10.4.4``); it is
never a dependency of nldem. Both codes get the SAME packing (``nldem.packing.cached_pack``), the
same bonds (the reference's absolute search tolerance = nldem's bond gap tolerance), material,
Rankine strength, friction and plate velocity, and run over the same physical time at equal threads,
each at its own largest stable time step (nldem: its automatic step; the reference: the largest
of a few candidates that stays stable in a short probe, see PEERS.md). Every mapped setting is
documented in ``benchmarks/PEERS.md``.

Reported (last output line, one JSON object):
  speed_ratio              particle-steps/s of nldem ÷ particle-steps/s of the reference (>1: we are faster per step)
  time_to_solution_ratio   nldem wall time ÷ reference wall time for the same physical time (<1: we finish sooner)
plus, per thread count, both codes' steps, time steps, wall times, and the apparent E of both
(same fit rule on both curves) and the peak stresses where a curve passed its peak.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "peers"))

from common import (fmt, last_json_line, machine_state, peak_if_valid, read_csv,  # noqa: E402
                    secant_modulus_fit)

VENV = HERE / ".venv-kratos"
PIP_SPEC = ["kratosmultiphysics==10.4.4", "kratosdemapplication==10.4.4"]
AREA = math.pi * 0.1 ** 2 / 4.0  # Ø100 mm cross-section


class SetupError(RuntimeError):
    pass


def log(*a):
    print(*a, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------
def venv_python() -> Path:
    return VENV / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def ensure_reference(reinstall=False) -> dict:
    """Create the reference's virtual environment and install it (once); return version info."""
    py = venv_python()
    check = [str(py), "-c", "import KratosMultiphysics, KratosMultiphysics.DEMApplication; "
             "import importlib.metadata as m; print('VERSION=' + m.version('kratosdemapplication'))"]
    if py.exists() and not reinstall:
        r = subprocess.run(check, capture_output=True, text=True)
        if r.returncode == 0:
            return {"kratosdemapplication": _version(r.stdout), "venv": str(VENV)}
    log(f"[vs_reference] creating {VENV} and installing {' '.join(PIP_SPEC)} (one time) ...")
    r = subprocess.run([sys.executable, "-m", "venv", str(VENV)], capture_output=True, text=True)
    if r.returncode != 0:
        raise SetupError(f"could not create the virtual environment {VENV}: {r.stderr.strip()[-500:]}")
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", *PIP_SPEC], capture_output=True,
                       text=True)
    if r.returncode != 0:
        raise SetupError("pip could not install the reference (" + " ".join(PIP_SPEC) + "); "
                         "check network/registry access or try the nearest version listed by "
                         "`pip index versions kratosdemapplication`. pip said: "
                         + (r.stderr.strip() or r.stdout.strip())[-800:])
    r = subprocess.run(check, capture_output=True, text=True)
    if r.returncode != 0:
        raise SetupError("the reference installed but does not import: " + r.stderr.strip()[-800:])
    return {"kratosdemapplication": _version(r.stdout), "venv": str(VENV)}


def _version(text):
    return next((ln.split("=", 1)[1] for ln in text.splitlines() if ln.startswith("VERSION=")), None)


# ---------------------------------------------------------------------------------------------
def run_ours(count, seed, threads, t_end, out_dir, packing_file, extra=("stop.max_strain=1.0", "stop.drop_fraction=0.01")):
    """nldem's ucs scenario on the packing file for t_end [s] (by default it runs the whole t_end)."""
    from nldem.scenarios.runner import run

    ov = [f"specimen.packing={packing_file}", "output.vtk_frames=0", "output.plot=false",
          "output.progress=false", f"solver.threads={threads}", f"stop.max_time={t_end!r}", *extra]
    s = run("ucs", ov, out_dir=str(out_dir), quiet=True, overwrite=True)
    hist = read_csv(Path(out_dir) / "history.csv")
    return s, hist


def run_reference(case_dir, threads, every, timeout, max_steps=0, ke=False):
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    cmd = [str(venv_python()), str(HERE / "peers" / "kratos_driver.py"), str(case_dir),
           "--threads", str(threads), "--every", str(every), "--search-control-off"]
    if max_steps:
        cmd += ["--max-steps", str(max_steps)]
    if ke:
        cmd.append("--ke")
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise SetupError(f"the reference ran past {timeout} s in {case_dir}; lower --time")
    res = last_json_line(r.stdout)
    if r.returncode != 0 or res is None:
        raise SetupError(f"the reference failed in {case_dir} (exit {r.returncode}): "
                         + (r.stderr.strip() or r.stdout.strip())[-1500:])
    res["process_wall_s"] = time.perf_counter() - t0
    return res, read_csv(Path(case_dir) / "history.csv")


def reference_curve(hist, velocity, length):
    """(strain, stress) of the reference: mean of the two plate forces / cross-section,
    compression positive; strain = plate approach / initial length."""
    import numpy as np

    t = hist["time"]
    stress = 0.5 * (hist["top_contact_fz"] - hist["bottom_contact_fz"]) / AREA
    strain = velocity * t / length
    return np.asarray(strain), np.asarray(stress)


# ---------------------------------------------------------------------------------------------
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="short run, 1 thread, no probe, no run to peak")
    ap.add_argument("--threads", type=int, nargs="+", default=None, help="thread counts (default 1 2)")
    ap.add_argument("--count", type=int, default=2000, help="spheres (default 2000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time", type=float, default=None,
                    help="physical time of the side-by-side runs [s] (default 2e-4; quick 2e-5)")
    ap.add_argument("--ref-dt", type=float, default=None,
                    help="reference time step [s]; default: probe candidates, keep the largest stable")
    ap.add_argument("--ref-dt-factors", type=float, nargs="+", default=[0.03, 0.02, 0.015],
                    help="probe candidates as fractions of min √(m*/k_n) (nldem's critical-step scale)")
    ap.add_argument("--ref-rmc", type=float, default=0.0,
                    help="reference ROTATIONAL_MOMENT_COEFFICIENT (1.0 blew up at every step tried; PEERS.md)")
    ap.add_argument("--ref-restitution", type=float, default=0.01,
                    help="reference COEFFICIENT_OF_RESTITUTION (0 gives NaN in 10.4.4; PEERS.md)")
    ap.add_argument("--ref-timeout", type=float, default=1800,
                    help="seconds allowed per reference run (default 1800)")
    ap.add_argument("--no-peak", action="store_true", help="skip nldem's own run to the peak")
    ap.add_argument("--out", default="runs/vs_reference", help="work directory")
    ap.add_argument("--reinstall", action="store_true")
    a = ap.parse_args(argv)
    threads = a.threads or ([1] if a.quick else [1, 2])
    t_end = a.time or (2e-5 if a.quick else 2e-4)
    out = Path(a.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    result = {"benchmark": "vs_reference", "machine": machine_state(), "count": a.count,
              "seed": a.seed, "physical_time_s": t_end, "threads": threads}

    try:
        result["reference"] = ensure_reference(a.reinstall)
    except SetupError as exc:
        result["error"] = str(exc)
        print(json.dumps(result))
        return 2

    import numpy as np

    from kratos_case import write_case
    from nldem.io.config import load_config
    from nldem.packing import cached_pack, make_shape

    cfg = load_config("ucs", [f"specimen.count={a.count}"])
    mat, fail, con, load = cfg["material"], cfg["failure"], cfg["contact"], cfg["loading"]
    p = cached_pack(make_shape("cylinder", diameter=0.1, height=0.2), a.count, seed=a.seed)
    packing_file = out / f"packing_{a.count}_{a.seed}.npz"
    p.save(packing_file)
    length = float(np.max(p.x[:, 2] + p.r) - np.min(p.x[:, 2] - p.r))

    # warm-up (JIT cache load) and the bond tolerance / time step of nldem
    log("[vs_reference] nldem warm-up ...")
    s0, _ = run_ours(a.count, a.seed, threads[0], 1e-6, out / "ours_warmup", packing_file)
    tol = s0["bond_tolerance"]
    dt_crit = s0["critical_time_step"]
    result["mapping"] = {"bond_gap_tolerance_m": tol, "nldem_bonds": s0["bonds"],
                         "nldem_time_step_s": s0["time_step"], "critical_scale_s": dt_crit,
                         "ref_rotational_moment_coefficient": a.ref_rmc,
                         "ref_restitution": a.ref_restitution,
                         "strength_Pa": fail["tensile_strength"]}
    case_kw = dict(young=mat["young_modulus"], poisson=mat["poisson_ratio"], density=mat["density"],
                   tensile_strength=fail["tensile_strength"], friction=con["friction"],
                   wall_friction=con["wall_friction"], restitution=a.ref_restitution,
                   velocity=load["velocity"], search_tolerance=tol,
                   rotational_moment_coefficient=a.ref_rmc)

    # reference time step: probe
    if a.ref_dt:
        ref_dt, probe = a.ref_dt, []
    elif a.quick:
        ref_dt, probe = 0.015 * dt_crit, []
    else:
        probe = []
        ref_dt = None
        mass = float(np.sum(mat["density"] * 4.0 / 3.0 * np.pi * p.r ** 3))
        ke_bound = 50 * 0.5 * mass * (0.5 * load["velocity"]) ** 2
        for f in sorted(a.ref_dt_factors, reverse=True):
            dt = f * dt_crit
            steps = 1000
            case = out / f"ref_probe_{f:g}"
            write_case(case, p.x, p.r, time_step=dt, final_time=steps * dt, **case_kw)
            log(f"[vs_reference] probing reference Δt = {f:g}·√(m*/k) = {dt:.3g} s ({steps} steps) ...")
            res, hist = run_reference(case, threads[0], 250, 1800, ke=True)
            ke_end = res.get("kinetic_energy_end")
            ok = (not res["blown_up"]) and ke_end is not None and math.isfinite(ke_end) and ke_end < ke_bound
            probe.append({"factor": f, "time_step": dt, "kinetic_energy_end": ke_end,
                          "kinetic_energy_bound": ke_bound, "stable": bool(ok)})
            if ok:
                ref_dt = dt
                break
        if ref_dt is None:
            result["error"] = "no probed reference time step was stable"
            result["probe"] = probe
            print(json.dumps(result))
            return 3
    result["reference_time_step_probe"] = probe
    result["reference_time_step_s"] = ref_dt

    by = {}
    for n in threads:
        log(f"[vs_reference] nldem, {n} thread(s), T = {t_end:g} s ...")
        s, h = run_ours(a.count, a.seed, n, t_end, out / f"ours_t{n}", packing_file)
        case = out / f"ref_t{n}"
        every = max(1, int(round((t_end / ref_dt) / 400)))
        write_case(case, p.x, p.r, time_step=ref_dt, final_time=t_end, **case_kw)
        log(f"[vs_reference] reference, {n} thread(s), Δt = {ref_dt:.3g} s, "
            f"{int(round(t_end / ref_dt))} steps ...")
        try:
            r, rh = run_reference(case, n, every, a.ref_timeout)
        except SetupError as exc:  # keep the other thread counts' results
            by[str(n)] = {"error": str(exc)[-600:], "ours": {"wall_time_s": s["wall_time_s"],
                          "particle_steps_per_s": s["particle_steps_per_s"], "steps": s["steps"]}}
            log(f"[vs_reference]   reference failed at {n} thread(s): {str(exc)[:200]}")
            continue
        e_ours = secant_modulus_fit(h["strain"], h["stress"])
        rs, rt = reference_curve(rh, load["velocity"], length)
        e_ref = secant_modulus_fit(rs, rt)
        ours_wall, ref_wall = s["wall_time_s"], r["loop_wall_s"]
        by[str(n)] = {
            "speed_ratio": s["particle_steps_per_s"] / r["particle_steps_per_s"],
            "time_to_solution_ratio": ours_wall / ref_wall,
            "ours": {"particles": s["particles"], "bonds": s["bonds"], "steps": s["steps"],
                     "time_step_s": s["time_step"], "time_s": s["time"], "wall_time_s": ours_wall,
                     "particle_steps_per_s": s["particle_steps_per_s"],
                     "apparent_E_Pa": e_ours, "final_stress_Pa": float(h["stress"][-1])},
            "reference": {"particles": r["particles"], "neighbour_pairs": r["bonds_from_histogram"],
                          "steps": r["steps"], "time_step_s": r["time_step"], "time_s": r["time"],
                          "wall_time_s": ref_wall, "particle_steps_per_s": r["particle_steps_per_s"],
                          "apparent_E_Pa": e_ref, "final_stress_Pa": float(rt[-1]) if len(rt) else None,
                          "blown_up": r["blown_up"]},
        }
        # a peak counts only after 3 wave transits (before that it is the loading transient)
        t_wave = length / math.sqrt(mat["young_modulus"] / mat["density"])
        late = rh["time"] > 3 * t_wave
        peak, _ = peak_if_valid(rt[late]) if late.any() else (None, None)
        by[str(n)]["reference"]["peak_stress_Pa"] = peak
        rse = 0.5 * (rh["top_fz"] - rh["bottom_fz"]) / AREA
        by[str(n)]["reference"]["apparent_E_elastic_part_Pa"] = secant_modulus_fit(rs, rse)
        log(f"[vs_reference]   ours {s['particle_steps_per_s']:.3g} p-steps/s, {ours_wall:.1f} s; "
            f"reference {r['particle_steps_per_s']:.3g} p-steps/s, {ref_wall:.1f} s; "
            f"E ours {fmt(e_ours)} Pa, reference {fmt(e_ref)} Pa")
    result["by_threads"] = by

    if not (a.quick or a.no_peak):
        log("[vs_reference] nldem to its peak (same packing, 1 run) ...")
        s, h = run_ours(a.count, a.seed, threads[-1], 1.0, out / "ours_peak", packing_file, extra=())
        result["ours_to_peak"] = {k: s.get(k) for k in ("peak_stress", "young_modulus", "poisson_ratio",
                                                       "steps", "time", "wall_time_s", "threads",
                                                       "particle_steps_per_s", "broken_bonds")}
        result["reference_to_peak"] = ("not run: at its stable time step the reference needs "
                                       f"~{int(s['time'] / ref_dt):,} steps to reach nldem's peak time "
                                       f"{s['time']:.3g} s")
    first = next((by[str(n)] for n in threads if "speed_ratio" in by[str(n)]), None)
    if first is None:
        result["error"] = "no reference run completed"
        print(json.dumps(result))
        return 4
    result["speed_ratio"] = first["speed_ratio"]
    result["time_to_solution_ratio"] = first["time_to_solution_ratio"]
    result["ratios_at_threads"] = next(n for n in threads if "speed_ratio" in by[str(n)])
    result["definitions"] = {
        "speed_ratio": "nldem particle-steps/s / reference particle-steps/s (same threads)",
        "time_to_solution_ratio": "nldem wall time / reference wall time for the same physical time"}
    (out / "result.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
