"""Pressure boundary, servo plates, hydrostatic / triaxial / tension scenarios, the envelope fits
and the refusal of bad confinement input (issue 17). Small specimens (1,000 spheres)."""
import math

import numpy as np
import pytest

from nldem.errors import ConfigError
from nldem.io.config import load_config
from nldem.scenarios.runner import build

FAST = ["output.vtk_frames=0", "output.progress=false", "output.plot=false"]
SMALL = ["specimen.count=1000", "loading.confinement_ramp=1e-3", "loading.hold=10"]


def _run_to_end(scen, sim, rows=None):
    hist = {c: [] for c in scen.history_columns}
    while True:
        sim.run(10)
        row = scen.history_row(sim)
        for c in hist:
            hist[c].append(row.get(c, np.nan))
        if scen.should_stop(sim, hist) or sim.time >= scen.max_time():
            break
    return {c: np.asarray(v) for c, v in hist.items()}


@pytest.fixture(scope="module")
def hydro():
    cfg = load_config("hydrostatic", SMALL + ["loading.confinement=10e6"])
    scen, sim, _ = build(cfg)
    hist = _run_to_end(scen, sim)
    return scen, sim, hist


def test_hydrostatic_pressure_gives_mean_stress_and_bulk_modulus(hydro):
    scen, sim, h = hydro
    p = 10e6
    s = scen.summarize(sim, h)
    b = scen.boundary
    # the boundary applies p over the current lateral area, the servo holds σ_zz = p
    assert abs(s["pressure_applied"] / p - 1) < 1e-9
    assert abs(s["axial_stress"] / p - 1) < 0.01
    # K = p/ε_v against E/(3(1 − 2ν)) (measured 1.040 at 1,000 spheres, 1.014 at 2,000)
    assert abs(s["bulk_modulus_ratio"] - 1) < 0.05, s["bulk_modulus_ratio"]
    # the volume average of the particles' own tensors is the virial of the boundary forces at
    # their points of action: the plates' σ_zz, and radially p Σ a_k (ρ_k + r_k) / V — the
    # exposed spheres' outer points lie inside the nominal surface R₀ (roughness ~ r/R)
    px = sim.p
    d = px.x[b.owners, :2] - px.x[:, :2].mean(axis=0)
    lever = np.hypot(d[:, 0], d[:, 1]) + px.r[b.owners]
    radial = p * np.sum(b.areas * lever) / np.sum(px.volume)  # = σ_xx + σ_yy
    predicted = (radial + s["axial_stress"]) / 3
    assert abs(s["mean_stress"] - predicted) < 0.01 * p, (s["mean_stress"], predicted)
    # and hence close to p (measured 0.958 p at 1,000 spheres, 0.966 p at 2,000: the 2% of the
    # issue needs a finer surface, see docs/tests/hydrostatic.md)
    assert abs(s["mean_stress_ratio"] - 1) < 0.05, s["mean_stress_ratio"]
    assert h["energy_balance_error"][-1] < 1e-6


def test_surface_detection_covers_the_lateral_surface(hydro):
    scen, sim, _ = hydro
    b = scen.boundary
    assert b.empty_cells <= 0.05 * b.n_theta * b.n_z
    # Σ a = 2π R̄ H, the owners are outer spheres, normals radial and unit
    assert abs(b.lateral_area - 2 * math.pi * b.radius * b.height) < 1e-9 * b.lateral_area
    rho = np.hypot(*(sim.p.x[b.owners, :2] - sim.p.x[:, :2].mean(axis=0)).T)
    assert np.median(rho + sim.p.r[b.owners]) > 0.9 * 0.05
    assert np.allclose(np.linalg.norm(b.normals, axis=1), 1.0) and np.all(b.normals[:, 2] == 0)


def test_servo_holds_a_step_of_its_target_without_overshoot():
    cfg = load_config("hydrostatic", SMALL + ["loading.confinement=5e6"])
    scen, sim, _ = build(cfg)
    _run_to_end(scen, sim)
    s1, s2 = 5e6, 10e6  # a step of the axial target, the lateral pressure held at 5 MPa
    tau = cfg["loading"]["servo_transits"] * scen.transit
    t_end = sim.time + 8 * tau
    out = []
    while sim.time < t_end:
        sim.run(10)
        scen.boundary.apply(sim)
        out.append(scen.servo.update(sim, s2, scen.area()))
    out = np.asarray(out)
    overshoot = (out.max() - s2) / (s2 - s1)
    assert overshoot < 0.02, overshoot
    assert abs(out[-len(out) // 8:].mean() / s2 - 1) < 0.005  # reached and held


def test_triaxial_lateral_stress_stays_at_p():
    p = 5e6
    cfg = load_config("triaxial", SMALL + [f"loading.confinement={p}", "loading.velocity=0.2",
                                           "contact.wall_friction=0"] + FAST)
    scen, sim, _ = build(cfg)
    h = _run_to_end(scen, sim)
    s = scen.summarize(sim, h)
    ax = h["stage"] == 1
    k = int(np.flatnonzero(ax)[np.argmax(h["deviatoric_stress"][ax])])
    upto = ax.copy()
    upto[k + 1:] = False
    assert s["peak_deviatoric_stress"] > 50e6 and h["broken_bonds"][k] > 0
    assert np.allclose(h["pressure_applied"][upto], p, rtol=1e-9)
    # the particles' lateral stress (volume average of their own tensors' σ_rr, the membrane a
    # contact) against p. Measured at 1,000 spheres, 0.2 m/s, frictionless plates: 0.978 p at
    # the end of the isotropic stage (the surface's roughness, see the hydrostatic test), sinking
    # to 0.93 p at the peak as cracks open. The 2% is NOT met at this size: this test
    # holds the measured band so that a change shows (with μ = 0.1 the plates' friction adds
    # confinement at the ends: +17% at the peak).
    lat = h["lateral_stress"][upto]
    start = h["lateral_stress"][np.flatnonzero(ax)[0]]
    assert abs(start / p - 1) < 0.035, start / p
    assert np.max(np.abs(lat / p - 1)) < 0.08, np.max(np.abs(lat / p - 1))


def test_tension_breaks_across_its_axis():
    cfg = load_config("tension", ["specimen.count=1000"] + FAST)
    scen, sim, _ = build(cfg)
    h = _run_to_end(scen, sim)
    s = scen.summarize(sim, h)
    sr = cfg["failure"]["tensile_strength"]
    # measured at 1,000 spheres: peak 5.18 MPa (σ_R = 6 MPa), stopped by the drop to half of it
    assert 0.5 * sr < s["peak_stress"] < 1.1 * sr, s["peak_stress"]
    assert s["stopped_by"] == "drop"
    # a plane normal to the axis that the crack has cut: most bonds crossing it are broken
    # (measured 74%), while a typical plane has few (median 9%)
    b, x = sim.b, sim.p.x0
    lo = np.minimum(x[b.i, 2], x[b.j, 2])
    hi = np.maximum(x[b.i, 2], x[b.j, 2])
    frac = []
    for z in np.linspace(x[:, 2].min(), x[:, 2].max(), 200):
        c = (lo < z) & (hi > z)
        frac.append(float(np.mean(b.intact[c] == 0)) if c.any() else 0.0)
    assert max(frac) > 0.6 and np.median(frac) < 0.2, (max(frac), np.median(frac))


def test_triaxial_unload_reload_loop_gives_the_elastic_secant_modulus():
    cfg = load_config("triaxial", SMALL + ["loading.confinement=2e6", "loading.velocity=0.2",
                                           "failure.surface=none", "loading.cycles=[6e-4]",
                                           "loading.unload_to=0.3", "stop.max_strain=1e-3"])
    scen, sim, _ = build(cfg)
    h = _run_to_end(scen, sim)
    s = scen.summarize(sim, h)
    assert len(s["cycles"]) == 1
    loop = s["cycles"][0]
    assert loop["strain_top"] >= 6e-4 and loop["stress_bottom"] <= 0.3 * loop["stress_top"]
    assert abs(loop["secant_modulus"] / s["young_modulus"] - 1) < 0.05, (loop, s["young_modulus"])


# ---- bad input, refused before the run -----------------------------------------------------
def test_negative_pressure_is_refused():
    with pytest.raises(ConfigError, match=r"loading\.confinement = -1000000\.0: must be >= 0 Pa"):
        load_config("triaxial", ["loading.confinement=-1e6"])


def test_a_ramp_too_fast_for_the_time_step_is_refused():
    cfg = load_config("hydrostatic", ["specimen.count=300", "loading.confinement_ramp=1e-6"])
    with pytest.raises(ConfigError, match=r"loading\.confinement_ramp = 1e-06: too fast"):
        build(cfg)


def test_cycles_out_of_order_are_refused():
    from nldem.scenarios.runner import scenario_class

    cfg = load_config("triaxial", ["loading.cycles=[2e-3, 1e-3]"])
    with pytest.raises(ConfigError, match=r"loading\.cycles = .*strictly increasing"):
        scenario_class("triaxial")(cfg)
    cfg = load_config("hydrostatic", ["loading.confinement=0"])
    with pytest.raises(ConfigError, match=r"loading\.confinement = 0\.0"):
        scenario_class("hydrostatic")(cfg)


# ---- envelope fits ---------------------------------------------------------------------------
def test_envelope_fits_recover_known_parameters():
    from nldem.calibrate.envelope import fit_hoek_brown, fit_mohr_coulomb

    s3 = np.array([0, 2, 5, 10, 20]) * 1e6
    phi, c = math.radians(35.0), 10e6
    k = (1 + math.sin(phi)) / (1 - math.sin(phi))
    mc = fit_mohr_coulomb(s3, 2 * c * math.cos(phi) / (1 - math.sin(phi)) + k * s3)
    assert abs(mc["friction_angle"] - 35.0) < 1e-6 and abs(mc["cohesion"] / c - 1) < 1e-9
    sc, m = 60e6, 12.0
    hb = fit_hoek_brown(s3, s3 + sc * np.sqrt(m * s3 / sc + 1))
    assert abs(hb["sigma_c"] / sc - 1) < 1e-9 and abs(hb["m"] / m - 1) < 1e-9


def test_envelope_command_refuses_a_negative_pressure(capsys):
    from nldem.cli import main

    assert main(["envelope", "triaxial", "--pressures", "0", "-5", "--out", "/nonexistent/x"]) == 2
    assert "loading.confinement" in capsys.readouterr().err
