"""Run a scenario from a resolved config: build, loop, write every output.

Outputs in the run directory: ``config.toml`` (resolved, first), ``history.csv``, VTK series
(``*_particles.pvd``, ``*_bonds.pvd``), the PNG plot, and ``summary.json`` last — its presence
means the run finished; every file is written atomically.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from ..io.atomic import prepare_output_dir
from ..io.config import dump_config, load_config
from ..io.history import HistoryWriter
from ..io.summary import write_summary
from ..io.vtk import VtkSeries
from ..contacts.verlet import ContactSet
from ..integrate.timestep import critical_time_step
from ..simulation import Simulation
from ..walls.plane import WallSet
from .specimen import bonded_from, law_options_from, material_from, packing_from


def scenario_class(name: str):
    from .bts import BTS
    from .elastic import Elastic
    from .shear import Shear
    from .ucs import UCS

    return {"elastic": Elastic, "ucs": UCS, "bts": BTS, "shear": Shear}[name]


def set_threads(n: int) -> int:
    import numba

    if n > 0:
        numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
    return numba.get_num_threads()


def build(cfg):
    """(scenario, simulation, extras) for a resolved config — everything before the loop."""
    from ..failure import get_surface

    fail = dict(cfg["failure"])
    if not fail.get("module"):
        fail.pop("module", None)
    surface = get_surface(fail["surface"], fail)  # validates before any long computation
    if surface.name == "none":
        surface = None
    scen = scenario_class(cfg["scenario"]["name"])(cfg)
    packing = packing_from(cfg)
    specimen = bonded_from(cfg, packing)
    p, b = specimen.particles, specimen.bonds
    opts = law_options_from(cfg)
    mat = material_from(cfg)
    walls = WallSet(scen.walls(specimen, packing), p.n)
    dt = cfg["solver"]["time_step"]
    dt_crit = critical_time_step(p.m, b.i, b.j, b.kn)
    if dt <= 0:
        dt = cfg["solver"]["safety_factor"] * dt_crit
    contacts = ContactSet(p.n, b.i, b.j, skin=0.2 * float(np.mean(p.r)))
    sim = Simulation(p, b, walls, opts.table(mat), dt, surface=surface,
                     local_damping=cfg["solver"]["local_damping"],
                     max_magnitude=opts.symmetrisation == "max_magnitude", contacts=contacts)
    sim.critical_time_step = dt_crit
    scen.start(sim)
    return scen, sim, {"specimen": specimen, "packing": packing}


def write_frame(vtk: VtkSeries, sim: Simulation) -> None:
    p, b = sim.p, sim.b
    broken = np.bincount(b.i, 1 - b.intact, minlength=p.n) + np.bincount(b.j, 1 - b.intact, minlength=p.n)
    vtk.write_particles(sim.time, p.x, p.r, {"displacement": p.x - p.x0, "velocity": p.v,
                                             "stress": p.sigma, "broken_bonds": broken,
                                             "skin": p.skin})
    vtk.write_bonds(sim.time, p.x, b.i, b.j, {"intact": b.intact, "area": b.area})


def run(source, overrides=None, out_dir="nldem-run", quiet=False, overwrite=False) -> dict:
    """Run a scenario (built-in name, TOML path or dict, plus ``KEY=VALUE`` overrides) and write
    its outputs into ``out_dir``; return the summary."""
    cfg = load_config(source, overrides)
    out = prepare_output_dir(out_dir, overwrite=overwrite)
    dump_config(cfg, out / "config.toml")
    threads = set_threads(cfg["solver"]["threads"])
    t_setup = time.perf_counter()
    scen, sim, extra = build(cfg)
    setup_s = time.perf_counter() - t_setup
    spec = extra["specimen"]
    hist = HistoryWriter(out / "history.csv", scen.columns)
    vtk = VtkSeries(out, prefix=scen.name)
    every = cfg["output"]["history_every"]
    t_max = scen.max_time()
    max_steps = cfg["solver"]["max_steps"] or np.iinfo(np.int64).max
    est_steps = int(min(max_steps, np.ceil(t_max / sim.dt)))
    frames = cfg["output"]["vtk_frames"]
    frame_every = max(1, est_steps // frames) if frames > 0 else 0
    progress = None
    if cfg["output"]["progress"] and not quiet:
        from tqdm import tqdm

        progress = tqdm(total=est_steps, unit="step", desc=scen.name, leave=False, mininterval=1.0,
                        miniters=max(1, 200 // every) * every)
    if frames > 0:
        write_frame(vtk, sim)
    t0 = time.perf_counter()
    rows = {c: [] for c in scen.columns}
    while True:
        sim.run(every)
        row = scen.record(sim)
        hist.append(row)
        for c in scen.columns:
            rows[c].append(row.get(c, np.nan))
        if frame_every and sim.step_count % frame_every < every:
            write_frame(vtk, sim)
        if progress is not None:
            progress.update(every)
            if sim.step_count % (50 * every) < every:
                progress.set_postfix_str(scen.progress_text(row) if hasattr(scen, "progress_text") else "", refresh=False)
        arrays = {c: np.asarray(v) for c, v in rows.items()}
        if (scen.should_stop(sim, arrays) or sim.time >= t_max or sim.step_count >= max_steps):
            break
        if not np.isfinite(sim.p.x).all():
            from ..errors import InstabilityError

            raise InstabilityError(
                f"non-finite positions at step {sim.step_count} (time step {sim.dt:.3g} s, "
                f"critical estimate {sim.critical_time_step:.3g} s): reduce solver.safety_factor")
    wall = time.perf_counter() - t0
    if progress is not None:
        progress.close()
    hist.close()
    if frames > 0:
        write_frame(vtk, sim)
    history = {c: np.asarray(v) for c, v in rows.items()}
    p, b = sim.p, sim.b
    summary = {
        "scenario": scen.name, "complete": True,
        "particles": p.n, "bonds": b.nb, "steps": sim.step_count, "time": sim.time,
        "time_step": sim.dt, "critical_time_step": sim.critical_time_step,
        "wall_time_s": wall, "setup_time_s": setup_s, "threads": threads,
        "particle_steps_per_s": p.n * sim.step_count / wall if wall > 0 else float("nan"),
        "bond_steps_per_s": b.nb * sim.step_count / wall if wall > 0 else float("nan"),
        "broken_bonds": sim.broken_bonds,
        "mean_coordination": 2.0 * b.nb / p.n, "bond_tolerance": spec.tolerance,
        "area_scale": spec.area_scale, "paper_volume_fraction": spec.paper_volume_fraction,
        "memory_per_bond_bytes": b.nbytes_per_bond(),
    }
    summary.update(scen.summarize(sim, history))
    if cfg["output"]["plot"]:
        scen.plot(history, out / f"{scen.name}.png")
    if len(sim.events):
        from ..io.atomic import atomic_savez

        atomic_savez(out / "break_events.npz", **sim.events.arrays())
    write_summary(out / "summary.json", summary)
    return summary
