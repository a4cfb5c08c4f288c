"""YADE side of ``benchmarks/vs_yade.py``: uniaxial compression of a Ø100 × 200 mm concrete cylinder
with YADE's concrete model (CpmMat / Law2_ScGeom_CpmPhys_Cpm), packed by ``pack.randomDensePack``
and compressed by ``UniaxialStrainer``. Run headless by YADE itself:

    NLDEM_YADE_PARAMS=params.json yade -n -x -j2 benchmarks/peers/yade_ucs.py

``params.json`` (written by vs_yade.py) holds every setting; the script writes ``history.csv``
(iter, time, strain, stress; compression positive) and ``summary.json`` into params["out_dir"]
and prints the summary as its last line. Written from YADE's documented API; see PEERS.md.
"""
import json
import math
import os
import time

from yade import pack

P = json.load(open(os.environ["NLDEM_YADE_PARAMS"]))
out = P["out_dir"]

mat = O.materials.append(CpmMat(young=P["young"], poisson=P["poisson"], density=P["density"],
                                frictionAngle=math.atan(P["friction"]), sigmaT=P["sigmaT"],
                                epsCrackOnset=P["epsCrackOnset"], relDuctility=P["relDuctility"]))
t0 = time.time()
h, d = P["height"], P["diameter"]
sp = pack.randomDensePack(pack.inCylinder((0, 0, -0.5 * h), (0, 0, 0.5 * h), 0.5 * d),
                          radius=P["radius"], rRelFuzz=P["rRelFuzz"],
                          spheresInCell=P["spheresInCell"], memoizeDb=P["memoizeDb"],
                          returnSpherePack=True)
sp.toSimulation(material=mat)
pack_s = time.time() - t0

feat = uniaxialTestFeatures(axis=2)
neg, pos, axis, area = feat["negIds"], feat["posIds"], feat["axis"], feat["area"]
O.dt = P["dt_safety"] * PWaveTimeStep()
R = P["interaction_radius"]
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(aabbEnlargeFactor=R, label="aabb")]),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=R, label="ig")],
                    [Ip2_CpmMat_CpmMat_CpmPhys()], [Law2_ScGeom_CpmPhys_Cpm()]),
    NewtonIntegrator(damping=P["damping"]),
    CpmStateUpdater(realPeriod=1e9),
    UniaxialStrainer(strainRate=-abs(P["strain_rate"]), axis=axis, asymmetry=0, posIds=pos,
                     negIds=neg, crossSectionArea=area, blockDisplacements=False,
                     blockRotations=False, setSpeeds=True, label="strainer"),
]
O.step()  # creates the cohesive links within interaction_radius, then back to touching only
ig.interactionDetectionFactor = 1.0
aabb.aabbEnlargeFactor = 1.0
n_inter = sum(1 for i in O.interactions if i.isReal)
n = len(O.bodies)

rows = []
peak, peak_i, peak_strain = 0.0, 0, 0.0
chunk = P["record_every"]
t_loop = time.time()
stop_reason = "max_steps"
while O.iter < P["max_steps"]:
    O.run(chunk, True)
    eps, sig = -strainer.strain, -strainer.avgStress
    rows.append((O.iter, O.time, eps, sig))
    if sig > peak:
        peak, peak_i, peak_strain = sig, O.iter, eps
    if peak > 0 and O.iter > peak_i and sig < P["drop_fraction"] * peak:
        stop_reason = "drop_fraction"
        break
    if eps > P["max_strain"]:
        stop_reason = "max_strain"
        break
    if not math.isfinite(sig):
        stop_reason = "non-finite stress"
        break
wall = time.time() - t_loop
steps = O.iter - 1  # the set-up step is not timed

with open(os.path.join(out, "history.csv"), "w") as f:
    f.write("iter,time,strain,stress\n")
    for r in rows:
        f.write("%d,%.10g,%.10g,%.10g\n" % r)


def fit_E(lo=0.1, hi=0.5):
    pre = [(e, s) for (_, _, e, s) in rows if rows and _ <= peak_i]
    sel = [(e, s) for e, s in pre if lo * peak <= s <= hi * peak]
    if len(sel) < 3:
        return float("nan")
    me = sum(e for e, _ in sel) / len(sel)
    ms = sum(s for _, s in sel) / len(sel)
    num = sum((e - me) * (s - ms) for e, s in sel)
    den = sum((e - me) ** 2 for e, _ in sel)
    return num / den if den > 0 else float("nan")


summary = {"code": "yade", "version": version if "version" in dir() else None,
           "threads": O.numThreads, "particles": n, "interactions": n_inter, "time_step": O.dt,
           "steps": steps, "time": O.time, "wall_time_s": wall, "pack_time_s": pack_s,
           "particle_steps_per_s": n * steps / wall if wall > 0 else None,
           "peak_stress": peak, "peak_step": peak_i, "peak_strain": peak_strain,
           "young_modulus": fit_E(), "cross_section_area": area, "stop_reason": stop_reason,
           "wall_time_to_peak_s": wall * (peak_i - 1) / steps if steps > 0 else None}
json.dump(summary, open(os.path.join(out, "summary.json"), "w"), indent=2)
print(json.dumps(summary), flush=True)
