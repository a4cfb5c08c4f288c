"""Helpers shared by ``benchmarks/vs_reference.py`` and ``benchmarks/vs_yade.py``."""
from __future__ import annotations

import csv
import json
import math
import os
import platform
import subprocess
import time

import numpy as np


def machine_state() -> dict:
    """Load and the busiest other processes when the benchmark starts (timings depend on them)."""
    state = {"cpu_count": os.cpu_count(), "platform": platform.platform(),
             "python": platform.python_version()}
    try:
        state["loadavg"] = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        pass
    try:
        out = subprocess.run(["ps", "-eo", "pid,pcpu,comm,args", "--sort=-pcpu"], capture_output=True,
                             text=True, timeout=10).stdout.splitlines()[1:6]
        me = os.getpid()
        state["top_processes"] = [" ".join(line.split()[:3]) + " " + " ".join(line.split()[3:])[:80]
                                  for line in out if line.split() and int(line.split()[0]) != me]
    except Exception:
        pass
    state["started"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    return state


def read_csv(path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    return {k: np.array([float(r[k]) if r[k] not in ("", "nan") else math.nan for r in rows])
            for k in rows[0]}


def secant_modulus_fit(strain, stress, lo=0.5, hi=1.0) -> float:
    """Slope of stress vs strain [Pa] by least squares over strain in [lo, hi]·max strain — the same
    rule for both codes (the first part of a short run is the loading wave's transient)."""
    e = np.asarray(strain, dtype=float)
    s = np.asarray(stress, dtype=float)
    ok = np.isfinite(e) & np.isfinite(s)
    e, s = e[ok], s[ok]
    if len(e) < 3 or np.max(e) <= 0:
        return math.nan
    emax = float(np.max(e))
    sel = (e >= lo * emax) & (e <= hi * emax)
    if sel.sum() < 3:
        return math.nan
    return float(np.polyfit(e[sel], s[sel], 1)[0])


def peak_if_valid(stress, drop=0.9):
    """(peak, index) if the curve passed a peak (fell below drop·max after it), else (None, None)."""
    s = np.asarray(stress, dtype=float)
    if len(s) == 0 or not np.isfinite(s).any():
        return None, None
    k = int(np.nanargmax(s))
    if k < len(s) - 1 and np.nanmin(s[k:]) < drop * s[k]:
        return float(s[k]), k
    return None, None


def last_json_line(text: str):
    for line in reversed(text.strip().splitlines()):
        line = line.strip()
        if line.startswith("{") and line.endswith("}"):
            try:
                return json.loads(line)
            except json.JSONDecodeError:
                continue
    return None


def fmt(x, nd=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.{nd}g}"
