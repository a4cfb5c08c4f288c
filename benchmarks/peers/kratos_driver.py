"""Run a case written by ``kratos_case.py`` with the reference implementation (Kratos
DEMApplication) and record the plate forces. Runs INSIDE the Kratos virtual environment:

    OMP_NUM_THREADS=N benchmarks/.venv-kratos/bin/python benchmarks/peers/kratos_driver.py CASE_DIR \
        --threads N --every 20 [--max-steps K]

It uses the reference's own analysis stage and solution loop (so the plates are moved exactly once
per step by the stage's InitializeSolutionStep), and only adds a FinalizeSolutionStep hook that sums
the forces on the nodes of the TOP and BOTTOM plates every ``--every`` steps. Only the solution
loop is timed (initialisation, file reading and the initial bond search are not). Writes
``CASE_DIR/history.csv`` (step, time, top_fz, bottom_fz, kinetic_energy) and prints one JSON line.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("case_dir")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--every", type=int, default=20)
    ap.add_argument("--max-steps", type=int, default=0, help="stop after this many steps (0 = FinalTime)")
    ap.add_argument("--blow-force", type=float, default=1e8,
                    help="stop and flag a blow-up when a plate force exceeds this [N]")
    ap.add_argument("--ke", action="store_true", help="also record the kinetic energy (slow)")
    ap.add_argument("--search-control-off", action="store_true",
                    help="set SEARCH_CONTROL 0 after initialisation (no neighbour search until failure)")
    a = ap.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", str(a.threads))
    os.chdir(a.case_dir)

    import KratosMultiphysics as KM
    from KratosMultiphysics import DEMApplication as DEM
    from KratosMultiphysics.DEMApplication.DEM_analysis_stage import DEMAnalysisStage

    try:
        KM.ParallelUtilities.SetNumThreads(a.threads)
    except Exception:  # older API
        pass
    KM.Logger.GetDefaultOutput().SetSeverity(KM.Logger.Severity.WARNING)

    rows = []
    state = {"step": 0, "t_loop0": None, "blown": False}

    class Stage(DEMAnalysisStage):
        def Initialize(self):
            super().Initialize()
            fem = self.rigid_face_model_part
            self._plates = {}
            for smp in fem.SubModelParts:
                ident = smp[KM.IDENTIFIER] if smp.Has(KM.IDENTIFIER) else smp.Name
                self._plates[ident] = list(smp.Nodes)
            if a.search_control_off:
                self.spheres_model_part.ProcessInfo.SetValue(DEM.SEARCH_CONTROL, 0)
            self._nodes = list(self.spheres_model_part.Nodes)
            if os.path.exists("neighbours_histogram.txt"):
                os.remove("neighbours_histogram.txt")  # the reference appends to it
            try:  # the reference's own count of initial neighbours (= bonds within the tolerance)
                self.PreUtilities.PrintNumberOfNeighboursHistogram(
                    self.spheres_model_part, os.path.abspath("neighbours_histogram.txt"))
            except Exception as exc:  # pragma: no cover - diagnostic only
                print("histogram failed:", exc, file=sys.stderr)

        def _plate_fz(self, name, var=None):
            var = var or DEM.ELASTIC_FORCES
            fz = 0.0
            for nd in self._plates.get(name, ()):
                fz += nd.GetSolutionStepValue(var)[2]
            return fz

        def _kinetic(self):
            ke = 0.0
            for nd in self._nodes:
                v = nd.GetSolutionStepValue(KM.VELOCITY)
                ke += 0.5 * nd.GetSolutionStepValue(KM.NODAL_MASS) * (v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
            return ke

        def FinalizeSolutionStep(self):
            super().FinalizeSolutionStep()
            state["step"] += 1
            k = state["step"]
            if k % a.every == 0:
                ftop, fbot = self._plate_fz("TOP"), self._plate_fz("BOTTOM")
                ctop, cbot = self._plate_fz("TOP", DEM.CONTACT_FORCES), self._plate_fz("BOTTOM", DEM.CONTACT_FORCES)
                rows.append((k, self.time, ftop, fbot, ctop, cbot,
                             self._kinetic() if a.ke else float("nan")))
                if not (math.isfinite(ftop) and math.isfinite(fbot)) or max(abs(ftop), abs(fbot)) > a.blow_force:
                    state["blown"] = True

        def KeepAdvancingSolutionLoop(self):
            if state["blown"]:
                return False
            if a.max_steps and state["step"] >= a.max_steps:
                return False
            return super().KeepAdvancingSolutionLoop()

        def RunSolutionLoop(self):
            state["t_loop0"] = time.perf_counter()
            super().RunSolutionLoop()
            state["t_loop1"] = time.perf_counter()

    with open("ProjectParametersDEM.json") as f:
        params = KM.Parameters(f.read())
    model = KM.Model()
    stage = Stage(model, params)
    t0 = time.perf_counter()
    stage.Initialize()
    t_init = time.perf_counter() - t0
    ke0 = stage._kinetic()
    stage.RunSolutionLoop()
    loop = state["t_loop1"] - state["t_loop0"]
    ke1 = stage._kinetic()
    n = stage.spheres_model_part.NumberOfElements(0)
    steps = state["step"]
    # bonds: the reference's neighbour histogram (initial neighbours, all within the tolerance)
    bonds = None
    hist = "neighbours_histogram.txt"
    if os.path.isfile(hist):
        try:
            tot = 0.0
            for line in open(hist):
                parts = line.replace(",", " ").split()
                if len(parts) >= 3:
                    try:
                        tot += float(parts[0]) * float(parts[2])
                    except ValueError:
                        pass
            bonds = tot / 2.0 if tot > 0 else None
        except OSError:
            pass
    dt = stage._GetSolver().dt
    try:
        stage.Finalize()
    except Exception:
        pass
    with open("history.csv", "w") as f:  # cwd is the case directory
        f.write("step,time,top_fz,bottom_fz,top_contact_fz,bottom_contact_fz,kinetic_energy\n")
        for row in rows:
            f.write("%d,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g\n" % row)
    out = {"code": "kratos", "particles": n, "bonds_from_histogram": bonds, "steps": steps,
           "time": steps * dt, "time_step": dt, "threads": a.threads, "loop_wall_s": loop,
           "init_wall_s": t_init, "particle_steps_per_s": n * steps / loop if loop > 0 else None,
           "blown_up": state["blown"], "kinetic_energy_end": ke1,
           "kratos_version": getattr(KM, "__version__", None)}
    print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
