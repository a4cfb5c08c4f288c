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
from ..io.schema import SCHEMA, F, Field, FloatList, fmt_value

__all__ = ["Parameter", "TestSpec", "CalibrationSpec", "SweepSpec", "load_spec", "DEFAULT_QUANTITY"]

DEFAULT_QUANTITY = {"ucs": "peak_stress", "bts": "peak_stress", "shear": "peak_force",
                    "elastic": "young_modulus"}
QUANTITIES = ("peak_stress", "peak_force", "young_modulus", "poisson_ratio", "peak_strain")
METHODS = ("staged", "least_squares")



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
# Field definitions of the calibration config: the same Field class as the nldem config schema
# (nldem.io.schema), so every value is checked by the same code and an error names its key the
# same way ("tests.ucs.target = -5000000.0: must be > 0 Pa or N"). A default of None marks a key
# that has no default (required, or derived from other keys). Structured entries (override lists,
# key lists, sweep value tables) have no schema type; they are checked by the functions below.
_STRUCTURED = object()  # placeholder type: checked by a dedicated function, not Field.validate

# fmt: off
CAL_FIELDS: dict[str, Field] = {
    "method":       F(str,   "staged", choices=METHODS, doc="the calibration method"),
    "surface":      F(str,   "", doc='yield surface set in every test (failure.surface); "" = as configured'),
    "budget":       F(int,   40, min=1, doc="most distinct simulations (cached ones included)"),
    "cycles":       F(int,   4, min=1, doc="most passes of the staged loop"),
    "aim":          F(float, 0.5, min=0, max=1, min_exclusive=True, doc="a root find aims at this fraction of each band"),
    "probes":       F(int,   0, min=0, doc="trial values per root-find round; 0 = number of workers"),
    "base":         F(_STRUCTURED, [], doc='overrides of every run: "KEY=VALUE" strings or a table'),
    "xtol":         F(float, 1e-3, min=0, min_exclusive=True, doc="smallest root-find bracket (in u)"),
    "fd_step":      F(float, 0.05, min=0, min_exclusive=True, doc="least squares: Jacobian step (fraction of the range)"),
    "stage_budget": F(int,   10, min=0, doc="most runs per stage; 0 = no limit"),
}
PAR_FIELDS: dict[str, Field] = {
    "start":        F(float, None, doc="start value (required)"),
    "min":          F(float, None, doc="lower bound (required)"),
    "max":          F(float, None, doc="upper bound (required)"),
    "scale":        F(str,   None, choices=("log", "linear"), doc='root-find variable; default "log" when min > 0, else "linear"'),
    "also":         F(_STRUCTURED, [], doc="config keys set to the same value"),
}
TEST_FIELDS: dict[str, Field] = {
    "scenario":     F(str,   None, doc="scenario name or TOML path; default: the test's name"),
    "target":       F(float, None, "Pa or N", min=0, min_exclusive=True, doc="target value (a peak stress or force magnitude)"),
    "tolerance":    F(float, None, min=0, max=1, min_exclusive=True, max_exclusive=True, doc="relative half band"),
    "low":          F(float, None, "Pa or N", min=0, min_exclusive=True, doc="lower edge of the band (with high)"),
    "high":         F(float, None, "Pa or N", min=0, min_exclusive=True, doc="upper edge of the band (with low)"),
    "quantity":     F(str,   None, choices=QUANTITIES, doc="summary quantity; default by scenario"),
    "vary":         F(str,   "", doc='the parameter this stage varies; "" = check only'),
    "max_change":   F(float, 0.0, min=0, doc="> 0: a stage moves its parameter by at most this fraction"),
    "overrides":    F(_STRUCTURED, [], doc='overrides of this test: "KEY=VALUE" strings or a table'),
}
SWEEP_FIELDS: dict[str, Field] = {
    "values":       F(_STRUCTURED, None, doc="parameter = [values] or {min, max, num, scale}"),
    "mode":         F(str,   "grid", choices=("grid", "zip"), doc="Cartesian product or i-th value of each"),
    "tests":        F(_STRUCTURED, None, doc="tests to run; default: all (or sweep.scenario)"),
    "scenario":     F(str,   None, doc="stand-alone sweep: one test named after this scenario"),
    "quantity":     F(str,   None, choices=QUANTITIES, doc="stand-alone sweep: its quantity"),
    "overrides":    F(_STRUCTURED, [], doc="stand-alone sweep: its overrides"),
    "plot_x":       F(str,   None, doc="parameter on the plot's x axis; default: the first"),
}
RANGE_FIELDS: dict[str, Field] = {  # sweep.values.KEY = {min, max, num, scale}
    "min":          F(float, None, doc="first value (required)"),
    "max":          F(float, None, doc="last value (required)"),
    "num":          F(int,   5, min=1, doc="number of values"),
    "scale":        F(str,   "linear", choices=("log", "linear"), doc="spacing"),
}
# fmt: on


def _table(where: str, table: Any, fields: Mapping[str, Field]) -> dict:
    """Check a TOML table against its field definitions: unknown keys are errors (with a
    suggestion); every present scalar value is validated and normalised by its Field (named
    ``where.key``); absent keys get their default (None: no default); structured entries are
    passed through for their own check."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where} = {fmt_value(table)}: expected a table [{where}]")
    for k in table:
        if k not in fields:
            import difflib

            close = difflib.get_close_matches(str(k), list(fields), n=1)
            hint = f"; did you mean '{where}.{close[0]}'?" if close else ""
            raise ConfigError(f"unknown key '{where}.{k}'{hint} (allowed: {', '.join(sorted(fields))})")
    out = {}
    for k, f in fields.items():
        if k not in table:
            out[k] = copy.deepcopy(f.default)
        elif f.type is _STRUCTURED:
            out[k] = table[k]
        else:
            out[k] = f.validate(f"{where}.{k}", table[k])
    return out


def _require(where: str, t: Mapping, keys) -> None:
    for k in keys:
        if t.get(k) is None:
            raise ConfigError(f"{where}: missing '{k}'")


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


def _names(where: str, v: Any, what: str) -> list[str]:
    """A name or a list of names (strings)."""
    if isinstance(v, str):
        return [v]
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise ConfigError(f"{where} = {fmt_value(v)}: expected a list of {what}")
    return list(v)


def _schema_number(where: str, name: str) -> Field:
    """The schema Field of a numeric nldem config key (a fitted or swept parameter)."""
    if name not in SCHEMA:
        import difflib

        close = difflib.get_close_matches(name, list(SCHEMA), n=1, cutoff=0.6)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise ConfigError(f"{where}: unknown parameter '{name}' (not an nldem config key){hint}")
    if SCHEMA[name].type not in (float, int):
        raise ConfigError(f"{where}: parameter '{name}' is not a numeric config key")
    return SCHEMA[name]


def _in_schema(where: str, name: str, value: float) -> None:
    """``value`` must also be a valid value of the config key ``name`` (its schema range)."""
    try:
        SCHEMA[name].validate(name, value)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _parameter(name: str, t: Any) -> Parameter:
    where = f"parameters.{name}"
    _schema_number(where, name)
    t = _table(where, t, PAR_FIELDS)
    _require(where, t, ("start", "min", "max"))
    start, lo, hi = t["start"], t["min"], t["max"]
    if not lo < hi:
        raise ConfigError(f"{where}: min = {fmt_value(lo)} must be < max = {fmt_value(hi)}")
    if not lo <= start <= hi:
        raise ConfigError(f"{where}.start = {fmt_value(start)} lies outside the bounds "
                          f"[{fmt_value(lo)}, {fmt_value(hi)}]")
    for k in ("min", "max", "start"):
        _in_schema(f"{where}.{k}", name, t[k])
    scale = t["scale"] if t["scale"] is not None else ("log" if lo > 0 else "linear")
    if scale == "log" and lo <= 0:
        raise ConfigError(f"{where}.scale = \"log\" needs min > 0, got min = {fmt_value(lo)}")
    also = _names(f"{where}.also", t["also"], "config keys")
    for a in also:
        _schema_number(f"{where}.also", a)
        for v in (lo, hi):
            _in_schema(f"{where}.also", a, v)
    return Parameter(name, start, lo, hi, scale, also)


def _test(name: str, t: Any, params: dict, need_target: bool = True) -> TestSpec:
    where = f"tests.{name}"
    if isinstance(t, Mapping) and not need_target and "target" not in t:  # a sweep-only test: no band
        t = {**t, "target": 1.0, "tolerance": 0.5}
    t = _table(where, t, TEST_FIELDS)
    scenario = t["scenario"] if t["scenario"] is not None else name
    if not scenario:
        raise ConfigError(f"{where}.scenario = {fmt_value(scenario)}: expected a scenario name or TOML path")
    _require(where, t, ("target",))
    target, tol, low, high = t["target"], t["tolerance"], t["low"], t["high"]
    has_band = low is not None or high is not None
    if tol is not None:
        if has_band:
            raise ConfigError(f"{where}: give either 'tolerance' or 'low'/'high', not both")
        low, high = target * (1 - tol), target * (1 + tol)
    elif has_band:
        if low is None or high is None:
            raise ConfigError(f"{where}: a band needs both 'low' and 'high'")
        if not low < target < high:
            raise ConfigError(f"{where}: inconsistent band: need 0 < low < target < high, got "
                              f"low = {fmt_value(low)}, target = {fmt_value(target)}, high = {fmt_value(high)}")
    else:
        raise ConfigError(f"{where}: missing 'tolerance' (or 'low' and 'high')")
    quantity = t["quantity"] if t["quantity"] is not None else DEFAULT_QUANTITY.get(scenario, "peak_stress")
    vary = t["vary"]
    if vary and vary not in params:
        raise ConfigError(f"{where}.vary = {fmt_value(vary)}: not one of the [parameters] "
                          f"({', '.join(params) or 'none'})")
    overrides = _overrides(f"{where}.overrides", t["overrides"])
    return TestSpec(name, scenario, target, low, high, quantity, vary, t["max_change"], overrides)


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


_TOP = {"calibration": F(_STRUCTURED, {}), "parameters": F(_STRUCTURED, {}),
        "tests": F(_STRUCTURED, {}), "sweep": F(_STRUCTURED, None)}


def load_spec(source: Any, *, budget: int | None = None, need_targets: bool = True) -> CalibrationSpec:
    """Parse and validate a calibration (or sweep) config; every run's nldem config is resolved
    once here, so any bad key or value is a :class:`ConfigError` before a simulation starts."""
    data, src = _load(source)
    data = _table("<top>", data, _TOP)
    cal = _table("calibration", data["calibration"], CAL_FIELDS)
    cal["base"] = _overrides("calibration.base", cal["base"])
    if budget is not None:
        cal["budget"] = CAL_FIELDS["budget"].validate("--budget", budget)
    spec = CalibrationSpec(parameters={}, tests={}, source=src, **cal)
    pars = data["parameters"]
    if not isinstance(pars, Mapping):
        raise ConfigError(f"parameters = {fmt_value(pars)}: expected tables [parameters.\"KEY\"]")
    for name, t in pars.items():
        spec.parameters[name] = _parameter(name, t)
    tests = data["tests"]
    if not isinstance(tests, Mapping):
        raise ConfigError(f"tests = {fmt_value(tests)}: expected tables [tests.NAME]")
    sweep = data["sweep"]
    if sweep is not None:
        sweep = _table("sweep", sweep, SWEEP_FIELDS)
        if sweep["scenario"] is not None:  # a stand-alone sweep: one test named after its scenario
            sc = sweep["scenario"]
            tests = dict(tests)
            tests.setdefault(sc, {"scenario": sc, "target": 1.0, "tolerance": 0.5,
                                  "quantity": sweep["quantity"] or DEFAULT_QUANTITY.get(sc, "peak_stress"),
                                  "overrides": sweep["overrides"]})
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


def _sweep_values(where: str, v: Any) -> list[float]:
    """One parameter's sweep values: a non-empty list of numbers or {min, max, num, scale}."""
    if isinstance(v, Mapping):
        t = _table(where, v, RANGE_FIELDS)
        _require(where, t, ("min", "max"))
        import numpy as np

        if t["scale"] == "log":
            if t["min"] <= 0 or t["max"] <= 0:
                raise ConfigError(f"{where}: a log scale needs min, max > 0")
            return [float(x) for x in np.geomspace(t["min"], t["max"], t["num"])]
        return [float(x) for x in np.linspace(t["min"], t["max"], t["num"])]
    if isinstance(v, list) and v:
        return F(FloatList(), None).validate(where, v)
    raise ConfigError(f"{where} = {fmt_value(v)}: expected a non-empty list of numbers")


def _sweep(t: Mapping, spec: CalibrationSpec) -> SweepSpec:
    values = t["values"]
    if not isinstance(values, Mapping) or not values:
        raise ConfigError("sweep.values: expected a table of parameter = [values] "
                          "(or {min, max, num, scale})")
    out = {}
    for name, v in values.items():
        where = f"sweep.values.{name}"
        _schema_number(where, name)
        out[name] = _sweep_values(where, v)
        for x in out[name]:
            _in_schema(where, name, x)
    mode = t["mode"]
    if mode == "zip" and len({len(v) for v in out.values()}) > 1:
        raise ConfigError("sweep.mode = \"zip\": every value list must have the same length")
    tests = t["tests"]
    if tests is None:
        tests = [t["scenario"]] if t["scenario"] is not None else list(spec.tests)
    tests = _names("sweep.tests", tests, "test names")
    for name in tests:
        if name not in spec.tests:
            raise ConfigError(f"sweep.tests: unknown test '{name}' (have {', '.join(spec.tests) or 'none'})")
    if not tests:
        raise ConfigError("sweep: no tests to run (add [tests.NAME] or sweep.scenario)")
    plot_x = t["plot_x"] if t["plot_x"] is not None else next(iter(out))
    if plot_x not in out:
        raise ConfigError(f"sweep.plot_x = {fmt_value(plot_x)}: not one of sweep.values")
    return SweepSpec(out, mode, tests, plot_x)
