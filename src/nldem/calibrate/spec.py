"""The calibration / sweep configuration: parse a TOML file (or dict), validate it completely
before any simulation runs, and hold it as small dataclasses.

Format (see ``docs/calibration.md`` and ``examples/calibration.toml``)::

    [calibration]
    method = "staged"        # "staged" (the paper's loop) or "least_squares"
    surface = "rankine"      # the yield surface, set in every test (failure.surface)
    budget = 40              # most distinct simulations (cached ones included)
    cycles = 4               # most passes of the staged loop
    aim = 0.5                # a root find aims at this fraction of each tolerance band
    probes = 0               # trial values evaluated concurrently per root-find round; 0 = workers
    base = ["specimen.count=2000", "loading.velocity=0.5"]   # overrides of every test

    [parameters."failure.tensile_strength"]
    start = 4e6
    min = 1e6
    max = 30e6               # scale = "log" (default when min > 0) or "linear"

    [tests.ucs]              # stage order = table order
    target = 55e6            # Pa (ucs, bts: peak_stress) or N (shear: peak_force)
    tolerance = 0.15         # relative half band; or low = ..., high = ...
    vary = "failure.tensile_strength"     # "" = check only
    overrides = ["specimen.count=3000"]
"""
from __future__ import annotations

import copy
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from ..errors import ConfigError
from ..io.config import load_config
from ..io.schema import SCHEMA, fmt_value

__all__ = ["Parameter", "TestSpec", "CalibrationSpec", "SweepSpec", "load_spec", "DEFAULT_QUANTITY"]

DEFAULT_QUANTITY = {"ucs": "peak_stress", "bts": "peak_stress", "shear": "peak_force",
                    "elastic": "young_modulus"}
QUANTITIES = ("peak_stress", "peak_force", "young_modulus", "poisson_ratio", "peak_strain")
METHODS = ("staged", "least_squares")

_CAL_KEYS = {"method", "surface", "budget", "cycles", "aim", "probes", "base", "xtol",
             "fd_step", "stage_budget"}
_PAR_KEYS = {"start", "min", "max", "scale", "also"}
_TEST_KEYS = {"scenario", "target", "tolerance", "low", "high", "quantity", "vary",
              "max_change", "overrides"}
_SWEEP_KEYS = {"values", "mode", "tests", "scenario", "quantity", "overrides", "plot_x"}


@dataclass
class Parameter:
    """A fitted config key (a dotted schema key) with bounds and start value."""
    name: str
    start: float
    min: float
    max: float
    scale: str = "log"  # root finds work on log(p) ("log") or p ("linear")
    also: list = field(default_factory=list)  # keys set to the same value (e.g. contact.wall_friction)

    def to_u(self, p: float) -> float:
        return math.log(p) if self.scale == "log" else float(p)

    def from_u(self, u: float) -> float:
        p = math.exp(u) if self.scale == "log" else float(u)
        return min(max(p, self.min), self.max)

    @property
    def u_bounds(self) -> tuple[float, float]:
        return self.to_u(self.min), self.to_u(self.max)


@dataclass
class TestSpec:
    """One laboratory test: its scenario, target band, and the parameter its stage varies."""
    name: str
    scenario: str
    target: float
    low: float
    high: float
    quantity: str
    vary: str = ""
    max_change: float = 0.0  # > 0: a stage moves its parameter by at most this fraction
    overrides: list = field(default_factory=list)

    def within(self, value) -> bool:
        return value is not None and math.isfinite(value) and self.low <= value <= self.high

    def log_error(self, value: float) -> float:
        """log(value / target): the quantity root finds drive to zero."""
        return math.log(max(value, 1e-300) / self.target)

    def band_error(self, value) -> float:
        """Signed error in units of the band: |e| <= 1 inside it (asymmetric bands allowed)."""
        if value is None or not math.isfinite(value):
            return math.inf
        h = self.log_error(value)
        half = math.log(self.high / self.target) if h >= 0 else math.log(self.target / self.low)
        return h / half

    def to_dict(self) -> dict:
        return {"name": self.name, "scenario": self.scenario, "quantity": self.quantity,
                "target": self.target, "low": self.low, "high": self.high, "vary": self.vary,
                "max_change": self.max_change, "overrides": list(self.overrides)}


@dataclass
class SweepSpec:
    values: dict            # parameter -> list of floats
    mode: str = "grid"      # "grid" (Cartesian product) or "zip" (the i-th value of each)
    tests: list = field(default_factory=list)
    plot_x: str = ""

    def points(self) -> list[dict]:
        import itertools

        names = list(self.values)
        if self.mode == "zip":
            return [dict(zip(names, vals)) for vals in zip(*(self.values[n] for n in names))]
        return [dict(zip(names, vals)) for vals in itertools.product(*(self.values[n] for n in names))]


@dataclass
class CalibrationSpec:
    parameters: dict                 # name -> Parameter (ordered)
    tests: dict                      # name -> TestSpec (stage order)
    method: str = "staged"
    surface: str = ""
    budget: int = 40
    cycles: int = 4
    aim: float = 0.5
    probes: int = 0
    xtol: float = 1e-3
    fd_step: float = 0.05
    stage_budget: int = 10
    base: list = field(default_factory=list)
    sweep: SweepSpec | None = None
    source: str = ""

    @property
    def start(self) -> dict:
        return {n: p.start for n, p in self.parameters.items()}

    def overrides_for(self, test: str, params: Mapping[str, float]) -> list[str]:
        """The ``KEY=VALUE`` list of one run: base, the test's own, the surface, the parameters."""
        t = self.tests[test]
        out = list(self.base) + list(t.overrides)
        if self.surface:
            out.append(f"failure.surface={self.surface}")
        for k, v in params.items():
            out.append(f"{k}={float(v)!r}")
            par = self.parameters.get(k)
            out += [f"{a}={float(v)!r}" for a in (par.also if par is not None else [])]
        return out

    def resolve(self, test: str, params: Mapping[str, float]):
        """The fully resolved nldem config of one run (a :class:`nldem.io.config.Config`)."""
        return load_config(self.tests[test].scenario, self.overrides_for(test, params))

    def to_dict(self) -> dict:
        return {"method": self.method, "surface": self.surface, "budget": self.budget,
                "cycles": self.cycles, "aim": self.aim, "base": list(self.base),
                "parameters": {n: vars(p).copy() for n, p in self.parameters.items()},
                "tests": {n: t.to_dict() for n, t in self.tests.items()}, "source": self.source}


# ---------------------------------------------------------------------------------------------
def _num(where: str, v: Any, *, positive=False, nonneg=False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{where} = {fmt_value(v)}: expected a finite number")
    if positive and v <= 0:
        raise ConfigError(f"{where} = {fmt_value(v)}: must be > 0")
    if nonneg and v < 0:
        raise ConfigError(f"{where} = {fmt_value(v)}: must be >= 0")
    return float(v)


def _int(where: str, v: Any, lo: int = 0) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise ConfigError(f"{where} = {fmt_value(v)}: expected an integer >= {lo}")
    return v


def _check_keys(where: str, table: Any, allowed: set) -> Mapping:
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where} = {fmt_value(table)}: expected a table [{where}]")
    for k in table:
        if k not in allowed:
            import difflib

            close = difflib.get_close_matches(str(k), sorted(allowed), n=1)
            hint = f"; did you mean '{where}.{close[0]}'?" if close else ""
            raise ConfigError(f"unknown key '{where}.{k}'{hint} (allowed: {', '.join(sorted(allowed))})")
    return table


def _overrides(where: str, v: Any) -> list[str]:
    if isinstance(v, Mapping):
        return [f"{k}={_toml_value(x)}" for k, x in v.items()]
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise ConfigError(f"{where} = {fmt_value(v)}: expected a list of \"KEY=VALUE\" strings "
                          "or a table of keys")
    return list(v)


def _toml_value(x: Any) -> str:
    import tomli_w

    return tomli_w.dumps({"v": x}).split("=", 1)[1].strip()


def _schema_number(where: str, name: str) -> None:
    if name not in SCHEMA:
        import difflib

        close = difflib.get_close_matches(name, list(SCHEMA), n=1, cutoff=0.6)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise ConfigError(f"{where}: unknown parameter '{name}' (not an nldem config key){hint}")
    if SCHEMA[name].type not in (float, int):
        raise ConfigError(f"{where}: parameter '{name}' is not a numeric config key")


def _parameter(name: str, t: Mapping) -> Parameter:
    where = f"parameters.{name}"
    _schema_number(where, name)
    _check_keys(where, t, _PAR_KEYS)
    for k in ("start", "min", "max"):
        if k not in t:
            raise ConfigError(f"{where}: missing '{k}'")
    start, lo, hi = (_num(f"{where}.{k}", t[k]) for k in ("start", "min", "max"))
    if not lo < hi:
        raise ConfigError(f"{where}: min = {fmt_value(lo)} must be < max = {fmt_value(hi)}")
    if not lo <= start <= hi:
        raise ConfigError(f"{where}.start = {fmt_value(start)} lies outside the bounds "
                          f"[{fmt_value(lo)}, {fmt_value(hi)}]")
    field_ = SCHEMA[name]
    for k, v in (("min", lo), ("max", hi), ("start", start)):
        try:
            field_.validate(name, v)
        except ConfigError as exc:
            raise ConfigError(f"{where}.{k}: {exc}") from None
    scale = t.get("scale", "log" if lo > 0 else "linear")
    if scale not in ("log", "linear"):
        raise ConfigError(f"{where}.scale = {fmt_value(scale)}: expected \"log\" or \"linear\"")
    if scale == "log" and lo <= 0:
        raise ConfigError(f"{where}.scale = \"log\" needs min > 0, got min = {fmt_value(lo)}")
    also = t.get("also", [])
    if isinstance(also, str):
        also = [also]
    if not isinstance(also, list):
        raise ConfigError(f"{where}.also = {fmt_value(also)}: expected a list of config keys")
    for a in also:
        _schema_number(f"{where}.also", a)
        for k, v in (("min", lo), ("max", hi)):
            try:
                SCHEMA[a].validate(a, v)
            except ConfigError as exc:
                raise ConfigError(f"{where}.also: {exc}") from None
    return Parameter(name, start, lo, hi, scale, list(also))


def _test(name: str, t: Mapping, params: dict, need_target: bool = True) -> TestSpec:
    where = f"tests.{name}"
    _check_keys(where, t, _TEST_KEYS)
    if not need_target and "target" not in t:  # a sweep-only test: no band
        t = {**t, "target": 1.0, "tolerance": 0.5}
    scenario = t.get("scenario", name)
    if not isinstance(scenario, str) or not scenario:
        raise ConfigError(f"{where}.scenario = {fmt_value(scenario)}: expected a scenario name or TOML path")
    if "target" not in t:
        raise ConfigError(f"{where}: missing 'target'")
    target = _num(f"{where}.target", t["target"])
    if target <= 0:
        raise ConfigError(f"{where}.target = {fmt_value(target)}: must be > 0 (a peak stress or force magnitude)")
    has_band = "low" in t or "high" in t
    if "tolerance" in t:
        tol = _num(f"{where}.tolerance", t["tolerance"])
        if not 0 < tol < 1:
            raise ConfigError(f"{where}.tolerance = {fmt_value(tol)}: must be a fraction in (0, 1)")
        low, high = target * (1 - tol), target * (1 + tol)
        if has_band:
            raise ConfigError(f"{where}: give either 'tolerance' or 'low'/'high', not both")
    elif has_band:
        if "low" not in t or "high" not in t:
            raise ConfigError(f"{where}: a band needs both 'low' and 'high'")
        low, high = _num(f"{where}.low", t["low"]), _num(f"{where}.high", t["high"])
        if not 0 < low < target < high:
            raise ConfigError(f"{where}: inconsistent band: need 0 < low < target < high, got "
                              f"low = {fmt_value(low)}, target = {fmt_value(target)}, high = {fmt_value(high)}")
    else:
        raise ConfigError(f"{where}: missing 'tolerance' (or 'low' and 'high')")
    quantity = t.get("quantity", DEFAULT_QUANTITY.get(scenario, "peak_stress"))
    if quantity not in QUANTITIES:
        raise ConfigError(f"{where}.quantity = {fmt_value(quantity)}: expected one of {', '.join(QUANTITIES)}")
    vary = t.get("vary", "")
    if not isinstance(vary, str):
        raise ConfigError(f"{where}.vary = {fmt_value(vary)}: expected one parameter name (a string)")
    if vary and vary not in params:
        raise ConfigError(f"{where}.vary = {fmt_value(vary)}: not one of the [parameters] "
                          f"({', '.join(params) or 'none'})")
    max_change = _num(f"{where}.max_change", t.get("max_change", 0.0), nonneg=True)
    overrides = _overrides(f"{where}.overrides", t.get("overrides", []))
    return TestSpec(name, scenario, target, low, high, quantity, vary, max_change, overrides)


def _load(source: Any) -> tuple[dict, str]:
    if isinstance(source, Mapping):
        return copy.deepcopy(dict(source)), ""
    path = Path(source)
    if not path.is_file():
        raise ConfigError(f"calibration config '{source}': no such file")
    try:
        with open(path, "rb") as f:
            return tomllib.load(f), os.fspath(path)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"calibration config '{source}': not valid TOML: {exc}") from None


def load_spec(source: Any, *, budget: int | None = None, need_targets: bool = True) -> CalibrationSpec:
    """Parse and validate a calibration (or sweep) config; every run's nldem config is resolved
    once here, so any bad key or value is a :class:`ConfigError` before a simulation starts."""
    data, src = _load(source)
    _check_keys("<top>", data, {"calibration", "parameters", "tests", "sweep"})
    cal = _check_keys("calibration", data.get("calibration", {}), _CAL_KEYS)
    method = cal.get("method", "staged")
    if method not in METHODS:
        raise ConfigError(f"calibration.method = {fmt_value(method)}: expected one of {', '.join(METHODS)}")
    surface = cal.get("surface", "")
    if not isinstance(surface, str):
        raise ConfigError(f"calibration.surface = {fmt_value(surface)}: expected a yield surface name")
    spec = CalibrationSpec(
        parameters={}, tests={}, method=method, surface=surface,
        budget=_int("calibration.budget", cal.get("budget", 40), 1),
        cycles=_int("calibration.cycles", cal.get("cycles", 4), 1),
        aim=_num("calibration.aim", cal.get("aim", 0.5), positive=True),
        probes=_int("calibration.probes", cal.get("probes", 0), 0),
        xtol=_num("calibration.xtol", cal.get("xtol", 1e-3), positive=True),
        fd_step=_num("calibration.fd_step", cal.get("fd_step", 0.05), positive=True),
        stage_budget=_int("calibration.stage_budget", cal.get("stage_budget", 10), 0),
        base=_overrides("calibration.base", cal.get("base", [])), source=src)
    if spec.aim > 1:
        raise ConfigError(f"calibration.aim = {fmt_value(spec.aim)}: must be in (0, 1]")
    if budget is not None:
        spec.budget = _int("--budget", budget, 1)
    pars = data.get("parameters", {})
    if not isinstance(pars, Mapping):
        raise ConfigError(f"parameters = {fmt_value(pars)}: expected tables [parameters.\"KEY\"]")
    for name, t in pars.items():
        spec.parameters[name] = _parameter(name, t)
    tests = data.get("tests", {})
    if not isinstance(tests, Mapping):
        raise ConfigError(f"tests = {fmt_value(tests)}: expected tables [tests.NAME]")
    sweep = data.get("sweep")
    if sweep is not None:
        sweep = _check_keys("sweep", sweep, _SWEEP_KEYS)
        if "scenario" in sweep:  # a stand-alone sweep: one test named after its scenario
            sc = sweep["scenario"]
            tests = dict(tests)
            tests.setdefault(sc, {"scenario": sc, "target": 1.0, "tolerance": 0.5,
                                  "quantity": sweep.get("quantity", DEFAULT_QUANTITY.get(sc, "peak_stress")),
                                  "overrides": sweep.get("overrides", [])})
    for name, t in tests.items():
        spec.tests[name] = _test(name, t, spec.parameters, need_targets)
    if need_targets:
        if not spec.tests:
            raise ConfigError("calibration: no [tests.NAME] tables: nothing to calibrate")
        if not spec.parameters:
            raise ConfigError("calibration: no [parameters.\"KEY\"] tables: nothing to fit")
        if spec.method == "staged" and not any(t.vary for t in spec.tests.values()):
            raise ConfigError("calibration: no test has 'vary': the staged loop has no stage")
    if sweep is not None:
        spec.sweep = _sweep(sweep, spec)
    # every run's config resolves (checks base/test overrides, conflicts with parameters)
    for tname, t in spec.tests.items():
        for ov in list(spec.base) + list(t.overrides):
            key = ov.split("=", 1)[0].strip()
            tied = {a for p in spec.parameters.values() for a in p.also}
            if key in spec.parameters or key in tied:
                raise ConfigError(f"tests.{tname}: override '{ov}' sets the fitted parameter "
                                  f"'{key}'; give its start value in [parameters.\"{key}\"] instead")
        try:
            cfg = spec.resolve(tname, spec.start)
        except ConfigError as exc:
            raise ConfigError(f"tests.{tname}: {exc}") from None
        if cfg["scenario"]["name"] not in DEFAULT_QUANTITY:
            raise ConfigError(f"tests.{tname}.scenario = {fmt_value(t.scenario)}: unknown scenario")
        if spec.surface:
            from ..failure import get_surface

            fail = dict(cfg["failure"])
            fail.pop("module", None) if not fail.get("module") else None
            try:
                get_surface(fail["surface"], fail)
            except ConfigError:
                raise
            except Exception as exc:  # noqa: BLE001 - a user surface's own complaint
                raise ConfigError(f"calibration.surface = {fmt_value(spec.surface)}: {exc}") from None
    return spec


def _sweep(t: Mapping, spec: CalibrationSpec) -> SweepSpec:
    values = t.get("values")
    if not isinstance(values, Mapping) or not values:
        raise ConfigError("sweep.values: expected a table of parameter = [values] "
                          "(or {min, max, num, scale})")
    out = {}
    for name, v in values.items():
        where = f"sweep.values.{name}"
        _schema_number(where, name)
        if isinstance(v, Mapping):
            _check_keys(where, v, {"min", "max", "num", "scale"})
            lo, hi = _num(f"{where}.min", v.get("min")), _num(f"{where}.max", v.get("max"))
            num = _int(f"{where}.num", v.get("num", 5), 1)
            scale = v.get("scale", "linear")
            import numpy as np

            if scale == "log":
                if lo <= 0 or hi <= 0:
                    raise ConfigError(f"{where}: a log scale needs min, max > 0")
                vals = list(np.geomspace(lo, hi, num))
            elif scale == "linear":
                vals = list(np.linspace(lo, hi, num))
            else:
                raise ConfigError(f"{where}.scale = {fmt_value(scale)}: expected \"log\" or \"linear\"")
        elif isinstance(v, list) and v:
            vals = [_num(f"{where}[{i}]", x) for i, x in enumerate(v)]
        else:
            raise ConfigError(f"{where} = {fmt_value(v)}: expected a non-empty list of numbers")
        for x in vals:
            SCHEMA[name].validate(name, float(x))
        out[name] = [float(x) for x in vals]
    mode = t.get("mode", "grid")
    if mode not in ("grid", "zip"):
        raise ConfigError(f"sweep.mode = {fmt_value(mode)}: expected \"grid\" or \"zip\"")
    if mode == "zip" and len({len(v) for v in out.values()}) > 1:
        raise ConfigError("sweep.mode = \"zip\": every value list must have the same length")
    tests = t.get("tests", [t["scenario"]] if "scenario" in t else list(spec.tests))
    if isinstance(tests, str):
        tests = [tests]
    for name in tests:
        if name not in spec.tests:
            raise ConfigError(f"sweep.tests: unknown test '{name}' (have {', '.join(spec.tests) or 'none'})")
    if not tests:
        raise ConfigError("sweep: no tests to run (add [tests.NAME] or sweep.scenario)")
    plot_x = t.get("plot_x", next(iter(out)))
    if plot_x not in out:
        raise ConfigError(f"sweep.plot_x = {fmt_value(plot_x)}: not one of sweep.values")
    return SweepSpec(out, mode, list(tests), plot_x)
