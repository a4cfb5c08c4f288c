"""``nldem envelope CONFIG --pressures 0 2 5 10 20``: the strength envelope of a specimen from
triaxial tests at several confining pressures, on the calibration machinery (the run cache keyed
by config hash, the Dask cluster of :mod:`nldem.calibrate.runs`).

Each pressure σ3 = p [Pa] runs the ``triaxial`` scenario of CONFIG with
``loading.confinement = p``; its peak axial stress σ1 = ``peak_axial_stress`` is a point of the
envelope (compression positive). Fits, by least squares over the points:

* Mohr–Coulomb: σ1 = σ_c + k σ3, k = (1 + sin φ)/(1 − sin φ), σ_c = 2c cos φ/(1 − sin φ):
  φ = asin((k − 1)/(k + 1)), c = σ_c (1 − sin φ)/(2 cos φ);
* Hoek–Brown (intact, s = 1, a = ½): σ1 = σ3 + σ_c (m σ3/σ_c + 1)^½, fitted by least squares in
  σ1 from the linear form (σ1 − σ3)² = σ_c² + m σ_c σ3 (σ_c = √intercept, m = slope/σ_c).

Beside them, the yield surface put into the bonds (``failure.*``) in the same plane: a
Mohr–Coulomb surface's line σ1 = 2c cos φ/(1 − sin φ) + k σ3; Rankine's σ_R bounds only the
tensile side (σ3 ≥ −σ_R, drawn as a vertical line), none in compression. And Richart et al.
(1928): f_cc = f_c + 4.1 σ3 from the σ3 = 0 point.

Writes ``envelope.csv`` (one row per pressure: confinement, peak σ1, peak q, strain at the peak,
run key, error), ``envelope.json`` (the fits) and ``envelope.png``.
"""
from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..io.atomic import atomic_write_text
from ..io.config import load_config
from .runs import DemEvaluator, Runner

RICHART_K = 4.1


class _Spec:
    """The minimal spec a DemEvaluator needs: one test, resolved by confinement."""

    def __init__(self, source, overrides):
        self.base = load_config(source, overrides)
        if self.base["scenario"]["name"] != "triaxial":
            raise ConfigError(f"scenario.name = {self.base['scenario']['name']!r}: the envelope "
                              f"needs a triaxial config")

        class _T:
            quantity = "peak_axial_stress"

        self.tests = {"triaxial": _T()}

    def resolve(self, test, params):
        return load_config(self.base.to_dict(), [f"{k}={v!r}" for k, v in params.items()])


def fit_mohr_coulomb(s3, s1) -> dict:
    """{k, sigma_c [Pa], friction_angle [deg], cohesion [Pa]} of σ1 = σ_c + k σ3."""
    k, sc = np.polyfit(s3, s1, 1)
    sphi = (k - 1.0) / (k + 1.0)
    phi = math.asin(max(-1.0, min(1.0, sphi)))
    c = sc * (1.0 - sphi) / (2.0 * math.cos(phi))
    return {"k": float(k), "sigma_c": float(sc), "friction_angle": math.degrees(phi),
            "cohesion": float(c)}


def fit_hoek_brown(s3, s1) -> dict:
    """{sigma_c [Pa], m [-]} of σ1 = σ3 + σ_c (m σ3/σ_c + 1)^½: least squares in σ1
    (``scipy.optimize.least_squares``, σ_c, m > 0), started from the linear fit of
    (σ1 − σ3)² = σ_c² + m σ_c σ3. That linear form alone fails when the points lie on a nearly
    straight line over a wide range of σ3 (its intercept comes out negative: at 12,000 spheres
    with Rankine bonds, k = 11 from 0 to 20 MPa); the σ1 fit then still finds the best curve."""
    from scipy.optimize import least_squares

    s3, s1 = np.asarray(s3, float), np.asarray(s1, float)
    b, a = np.polyfit(s3, (s1 - s3) ** 2, 1)
    if a > 0 and b > 0:
        sc0, m0 = math.sqrt(a), b / math.sqrt(a)
    else:  # start from the unconfined point and a moderate m
        sc0, m0 = float(max(s1[np.argmin(s3)] - s3.min(), 1.0)), 10.0
    scale = float(max(abs(s1).max(), 1.0))

    def resid(p):
        sc, m = p[0] * scale, p[1]
        return (s3 + sc * np.sqrt(np.maximum(m * s3 / sc + 1.0, 0.0)) - s1) / scale

    sol = least_squares(resid, [sc0 / scale, m0], bounds=([1e-12, 1e-12], [np.inf, np.inf]),
                        xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return {"sigma_c": float(sol.x[0] * scale), "m": float(sol.x[1])}


def input_surface(cfg) -> dict:
    f = cfg["failure"]
    out = {"surface": f["surface"]}
    if f["surface"] in ("mohr_coulomb", "mohr_coulomb_cutoff", "drucker_prager"):
        phi = math.radians(f["friction_angle"])
        k = (1 + math.sin(phi)) / (1 - math.sin(phi))
        out.update(k=k, sigma_c=2 * f["cohesion"] * math.cos(phi) / (1 - math.sin(phi)))
    if f["surface"] in ("rankine", "mohr_coulomb_cutoff"):
        out["tensile_strength"] = f["tensile_strength"]
    return out


def envelope(source, pressures_mpa, overrides=None, out_dir="nldem-envelope", client=None,
             cache_dir=None, quiet=True) -> dict:
    """Run the triaxial test of ``source`` at each pressure [MPa]; write the CSV, JSON and PNG
    (module docstring) into ``out_dir``; return the JSON's dict."""
    ps = [float(p) for p in pressures_mpa]
    if not ps:
        raise ConfigError("envelope: give at least one pressure (--pressures 0 2 5 ...)")
    bad = [p for p in ps if p < 0]
    if bad:
        raise ConfigError(f"loading.confinement = {bad[0] * 1e6!r}: must be >= 0 Pa "
                          f"(--pressures in MPa)")
    spec = _Spec(source, overrides or [])
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ev = DemEvaluator(spec, Path(cache_dir) if cache_dir else out / "runs")
    runner = Runner(ev, client=client)
    recs = runner.map([("triaxial", {"loading.confinement": p * 1e6}) for p in ps])
    rows = []
    for p, r in zip(ps, recs):
        s = _full_summary(r)
        rows.append({"confinement": p * 1e6, "peak_axial_stress": r.value,
                     "peak_deviatoric_stress": s.get("peak_deviatoric_stress"),
                     "peak_strain": s.get("peak_strain"),
                     "lateral_stress_max_error": s.get("lateral_stress_max_error"),
                     "run": r.key[:16], "error": r.error})
        if not quiet:
            v = "failed: " + r.error if r.value is None else f"σ1 = {r.value / 1e6:.2f} MPa"
            print(f"σ3 = {p:g} MPa: {v}", flush=True)
    ok = [(r["confinement"], r["peak_axial_stress"]) for r in rows if r["peak_axial_stress"] is not None]
    result = {"points": rows, "input_surface": input_surface(spec.base),
              "richart_k": RICHART_K, "particles": spec.base["specimen"]["count"]}
    if len(ok) >= 2:
        s3, s1 = np.array(ok).T
        result["mohr_coulomb"] = fit_mohr_coulomb(s3, s1)
        result["hoek_brown"] = fit_hoek_brown(s3, s1)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({c: "" if v is None else v for c, v in r.items()})
    atomic_write_text(out / "envelope.csv", buf.getvalue())
    atomic_write_text(out / "envelope.json", json.dumps(result, indent=2) + "\n")
    _plot(out / "envelope.png", result)
    if not quiet:
        mc = result.get("mohr_coulomb")
        if mc:
            print(f"Mohr–Coulomb: k = {mc['k']:.2f}, φ = {mc['friction_angle']:.1f}°, "
                  f"c = {mc['cohesion'] / 1e6:.2f} MPa; Hoek–Brown: σ_c = "
                  f"{result['hoek_brown']['sigma_c'] / 1e6:.1f} MPa, m = {result['hoek_brown']['m']:.1f}")
        print(f"outputs in {out}: envelope.csv, envelope.json, envelope.png")
    return result


def _full_summary(rec) -> dict:
    from ..io.summary import read_summary

    f = Path(rec.run_dir) / "summary.json"
    try:
        return read_summary(f) if f.is_file() else {}
    except (OSError, ValueError):
        return {}


def _plot(path: Path, res: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plots import save_figure

    pts = [(r["confinement"] / 1e6, r["peak_axial_stress"] / 1e6) for r in res["points"]
           if r["peak_axial_stress"] is not None]
    fig, ax = plt.subplots(figsize=(6.4, 4.6), dpi=110)
    if pts:
        s3, s1 = np.array(pts).T
        ax.plot(s3, s1, "ko", label="nldem triaxial peaks")
        x = np.linspace(0, max(s3.max(), 1.0) * 1.1, 50)
        mc = res.get("mohr_coulomb")
        if mc:
            ax.plot(x, mc["sigma_c"] / 1e6 + mc["k"] * x, "-", color="tab:blue",
                    label=f"Mohr–Coulomb fit: k = {mc['k']:.2f}, φ = {mc['friction_angle']:.0f}°, "
                          f"c = {mc['cohesion'] / 1e6:.1f} MPa")
            hb = res["hoek_brown"]
            if hb["sigma_c"] == hb["sigma_c"]:
                sc = hb["sigma_c"] / 1e6
                ax.plot(x, x + sc * np.sqrt(np.maximum(hb["m"] * x / sc + 1, 0)), "--",
                        color="tab:green", label=f"Hoek–Brown fit: σ_c = {sc:.0f} MPa, m = {hb['m']:.1f}")
        f0 = [v for t, v in pts if t == 0]
        if f0:
            ax.plot(x, f0[0] + RICHART_K * x, ":", color="tab:gray",
                    label="Richart 1928: f_c + 4.1 σ3")
        inp = res["input_surface"]
        if "k" in inp:
            ax.plot(x, inp["sigma_c"] / 1e6 + inp["k"] * x, "-.", color="tab:red",
                    label=f"bond surface ({inp['surface']}): k = {inp['k']:.1f}")
        if "tensile_strength" in inp:
            ax.axvline(-inp["tensile_strength"] / 1e6, color="tab:red", lw=0.8,
                       label=f"bond Rankine cut-off σ3 = −{inp['tensile_strength'] / 1e6:g} MPa")
        ax.set_ylim(0, max(s1.max() * 1.3, 1.0))
    ax.set_xlabel("σ3 = confinement [MPa]")
    ax.set_ylabel("σ1 at the peak [MPa]")
    ax.set_title(f"strength envelope ({res['particles']} spheres)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    save_figure(fig, path)


def handle_envelope(args) -> int:
    from .runs import close_client, make_client

    client = make_client(args.workers, args.scheduler, threads=args.threads) \
        if (args.workers or args.scheduler) else None
    try:
        envelope(args.config, args.pressures, overrides=args.set, out_dir=args.out,
                 client=client, cache_dir=args.cache, quiet=args.quiet)
    finally:
        close_client(client)
    return 0


def register(subparsers):
    e = subparsers.add_parser(
        "envelope", help="strength envelope: triaxial peaks σ1(σ3) with Mohr–Coulomb and "
                         "Hoek–Brown fits",
        description="Run the triaxial test of CONFIG at each confining pressure; write "
                    "envelope.csv, envelope.json and envelope.png (σ1 against σ3 with fitted "
                    "Mohr–Coulomb and Hoek–Brown envelopes beside the bonds' yield surface).")
    e.add_argument("config", help="a triaxial config: `triaxial` or a TOML file")
    e.add_argument("--pressures", type=float, nargs="+", default=[0, 2, 5, 10, 20],
                   metavar="MPA", help="confining pressures in MPa (default 0 2 5 10 20)")
    e.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key of every run, repeatable")
    e.add_argument("--workers", type=int, default=0,
                   help="Dask LocalCluster worker processes (default 0: serial, no Dask)")
    e.add_argument("--threads", type=int, default=1, help="numba threads per worker")
    e.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask cluster (tcp://host:8786 or a scheduler JSON file)")
    e.add_argument("--out", default="nldem-envelope", help="output directory")
    e.add_argument("--cache", default=None, metavar="DIR", help="run cache (default OUT/runs)")
    e.add_argument("--quiet", action="store_true")
    e.set_defaults(func=handle_envelope)
    return e
