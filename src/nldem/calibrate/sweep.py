"""``nldem sweep``: a parameter study (a grid or zipped lists of values) on the calibration
machinery: the same config format, run cache and Dask cluster. Writes ``sweep.csv`` (one row per
parameter point: the parameters, then ``<test>.<quantity>`` per test) and ``sweep.png``.
"""
from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Callable

from ..errors import ConfigError
from ..io.atomic import atomic_path, atomic_write_text
from .runs import DemEvaluator, FunctionEvaluator, Runner
from .spec import CalibrationSpec, load_spec

__all__ = ["sweep"]


def sweep(spec, evaluate: Callable[[str, dict], float] | None = None, out_dir="nldem-sweep",
          client=None, cache_dir=None, quiet: bool = True) -> list[dict]:
    """Run every (point, test) concurrently; write ``sweep.csv`` and ``sweep.png``; return the rows."""
    if not isinstance(spec, CalibrationSpec):
        spec = load_spec(spec, need_targets=False)
    if spec.sweep is None:
        raise ConfigError("sweep: the config has no [sweep] table (sweep.values = {KEY = [...]})")
    sw = spec.sweep
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs_dir = Path(cache_dir) if cache_dir else out / "runs"
    ev = DemEvaluator(spec, runs_dir) if evaluate is None else FunctionEvaluator(evaluate, runs_dir)
    runner = Runner(ev, client=client)
    points = [{**spec.start, **pt} for pt in sw.points()]
    items = [(t, p) for p in points for t in sw.tests]
    recs = runner.map(items)
    rows = []
    pnames = list(dict.fromkeys(list(sw.values) + list(spec.start)))
    for k, p in enumerate(points):
        row = {n: p[n] for n in pnames}
        for j, t in enumerate(sw.tests):
            r = recs[k * len(sw.tests) + j]
            row[f"{t}.{spec.tests[t].quantity}"] = r.value
            row[f"{t}.run"] = r.key[:16]
            row[f"{t}.error"] = r.error
        rows.append(row)
        if not quiet:
            print(", ".join(f"{c}={v:.5g}" if isinstance(v, float) else f"{c}={v}" for c, v in row.items()
                        if v != ""),
                  flush=True)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({c: "" if v is None else v for c, v in r.items()})
    atomic_write_text(out / "sweep.csv", buf.getvalue())
    try:
        _plot(out / "sweep.png", spec, rows)
    except Exception as exc:  # noqa: BLE001
        if not quiet:
            print(f"sweep plot not written: {exc}")
    if not quiet:
        print(f"{len(rows)} points, {runner.new} new runs, {runner.cached} cached; "
              f"{out / 'sweep.csv'}, {out / 'sweep.png'}")
    return rows


def _plot(path: Path, spec, rows) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sw = spec.sweep
    x = sw.plot_x
    others = [n for n in sw.values if n != x]
    fig, axes = plt.subplots(len(sw.tests), 1, figsize=(6.5, 3.2 * len(sw.tests)), squeeze=False)
    for ax, t in zip(axes[:, 0], sw.tests):
        col = f"{t}.{spec.tests[t].quantity}"
        groups: dict[tuple, list] = {}
        for r in rows:
            groups.setdefault(tuple(r[o] for o in others), []).append(r)
        for g, rs in groups.items():
            rs = sorted((r for r in rs if r[col] is not None), key=lambda r: r[x])
            label = ", ".join(f"{o.rsplit('.', 1)[-1]}={v:.3g}" for o, v in zip(others, g)) or None
            ax.plot([r[x] for r in rs], [r[col] for r in rs], "o-", label=label)
        ax.set_xlabel(x)
        ax.set_ylabel(col)
        if others:
            ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
