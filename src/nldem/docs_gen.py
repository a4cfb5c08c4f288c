"""The config-key reference, from the schema: ``nldem keys [SCENARIO]`` and ``docs/config.md``.

Both come from :data:`nldem.io.schema.SCHEMA` (type, unit, default, range or choices, meaning)
and the built-in scenario files (``nldem/scenarios/configs/*.toml``, whose values replace the
schema defaults), so they cannot disagree with what the validation accepts.

Regenerate ``docs/config.md`` after changing the schema or a built-in scenario file::

    python -m nldem.docs_gen            # writes docs/config.md
    python -m nldem.docs_gen --check    # exit status 1 if docs/config.md is out of date

(``tests/test_docs.py`` fails while the file is out of date.)
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from .io.config import builtin_scenarios, load_config
from .io.schema import SCHEMA, Field, FloatDict, FloatList, fmt_value, tables

#: docs/config.md of the source tree this module belongs to (src/nldem/ -> repository root)
CONFIG_MD = Path(__file__).resolve().parents[2] / "docs" / "config.md"

COLUMNS = ("key", "type", "unit", "default", "range / choices", "meaning")


def type_label(f: Field) -> str:
    """Short type name: ``float``, ``int``, ``bool``, ``str``, ``list[float] (3)``, ``dict[str, float]``."""
    t = f.type
    if isinstance(t, FloatList):
        return f"list[float] ({t.length})" if t.length else "list[float]"
    if isinstance(t, FloatDict):
        return "dict[str, float]"
    return t.__name__


def fmt_number(v: float) -> str:
    """A float as a short TOML number: ``0.05``, ``6e6``, ``4e10``, ``1.45e7`` (exact)."""
    if v == 0 or not math.isfinite(v) or 1e-3 <= abs(v) < 1e5:
        return repr(v)
    mant, exp = f"{v:.15e}".split("e")
    mant = mant.rstrip("0").rstrip(".")
    s = f"{mant}e{int(exp)}"
    return s if float(s) == v else repr(v)


def fmt_default(v: Any) -> str:
    """A value as it would be written in TOML or after ``--set KEY=``."""
    if isinstance(v, float):
        return fmt_number(v)
    if isinstance(v, list):
        return "[" + ", ".join(fmt_default(e) for e in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {fmt_default(e)}" for k, e in v.items()) + "}"
    return fmt_value(v)


def range_label(f: Field) -> str:
    """``> 0``, ``[0, 0.5)``, ``>= 10``, ``one of "a", "b"`` or ``""`` (each element of a list)."""
    if f.choices:
        return "one of " + ", ".join(fmt_value(c) for c in f.choices)
    lo, hi = f.min, f.max
    if lo is not None and hi is not None:
        s = f"{'(' if f.min_exclusive else '['}{lo:g}, {hi:g}{')' if f.max_exclusive else ']'}"
    elif lo is not None:
        s = f"{'>' if f.min_exclusive else '>='} {lo:g}"
    elif hi is not None:
        s = f"{'<' if f.max_exclusive else '<='} {hi:g}"
    else:
        return ""
    return f"each {s}" if isinstance(f.type, (FloatList, FloatDict)) else s


def key_rows(scenario: str | None = None) -> list[dict[str, Any]]:
    """One dict per schema key, in schema order: ``key``, ``type``, ``unit``, ``default`` (the
    value resolved for ``scenario`` — a built-in name or a TOML path — or the schema default
    when None), ``schema_default``, ``from_scenario`` (the scenario sets it), ``range``,
    ``meaning``. Both defaults are formatted as TOML text."""
    cfg = load_config(scenario) if scenario is not None else None
    rows = []
    for key, f in SCHEMA.items():
        value = cfg.get_path(key) if cfg is not None else f.default
        rows.append({"key": key, "type": type_label(f), "unit": f.unit,
                     "default": fmt_default(value), "schema_default": fmt_default(f.default),
                     "from_scenario": value != f.default, "range": range_label(f),
                     "meaning": f.doc})
    return rows


def format_keys(scenario: str | None = None) -> str:
    """The text ``nldem keys [SCENARIO]`` prints: one line per key, aligned columns."""
    rows = key_rows(scenario)
    cells = [[r["key"], r["type"], r["unit"], r["default"] + (" *" if r["from_scenario"] else ""),
              r["range"], r["meaning"]] for r in rows]
    head = list(COLUMNS)
    width = [max(len(c[k]) for c in cells + [head]) for k in range(5)]
    width = [min(w, cap) for w, cap in zip(width, (30, 18, 14, 30, 44))]

    def line(c):
        return "  ".join(s.ljust(w) for s, w in zip(c[:5], width)) + "  " + c[5]

    out = [line(head), line(["-" * w for w in width] + ["-" * 7])]
    out += [line(c) for c in cells]
    where = (f"scenario '{scenario}'" if scenario is not None else "the schema (no scenario)")
    out.append("")
    out.append(f"Defaults of {where}; unit '-': dimensionless (a ratio, count, flag, name or path).")
    if any(r["from_scenario"] for r in rows):
        out.append("* set by the scenario's file (differs from the schema default). "
                   "Change any key with --set KEY=VALUE.")
    return "\n".join(out).rstrip() + "\n"


def _md(s: str) -> str:
    return s.replace("|", "\\|")


def _code(s: str) -> str:
    return f"`{s}`" if s else ""


def config_markdown() -> str:
    """The text of ``docs/config.md``."""
    scen = list(builtin_scenarios())
    rows = key_rows(None)
    per = {name: {r["key"]: r for r in key_rows(name)} for name in scen}
    out = [
        "# Configuration keys",
        "",
        "<!-- Generated by `python -m nldem.docs_gen` from src/nldem/io/schema.py and",
        "     src/nldem/scenarios/configs/*.toml. Do not edit by hand: edit those and regenerate",
        "     (tests/test_docs.py fails while this file is out of date). -->",
        "",
        "Every key of a run's configuration, by its dotted name (`table.key`). A run resolves",
        "them as: schema default ← the scenario's file (`src/nldem/scenarios/configs/NAME.toml`,",
        "or your own TOML file) ← `--set KEY=VALUE` overrides. An unknown key, or a value of the",
        "wrong type or outside its range, is refused before anything runs. Units are SI; `-`",
        "means dimensionless (a ratio, a count, a flag, a name or a path). Ranges apply to each",
        "element of a list. `nldem keys SCENARIO` prints the same table with the defaults",
        "resolved for that scenario (a built-in name or a TOML file).",
        "",
        "The resolved configuration of every run is written to its `config.toml`.",
        "",
    ]
    for table in tables():
        out += [f"## `[{table}]`", "",
                "| key | type | unit | default | range / choices | meaning |",
                "|---|---|---|---|---|---|"]
        for r in rows:
            if r["key"].split(".", 1)[0] != table:
                continue
            out.append("| " + " | ".join([
                f"`{r['key']}`", _md(r["type"]), _md(r["unit"]), _md(_code(r["schema_default"])),
                _md(r["range"]), _md(r["meaning"])]) + " |")
        out.append("")
    out += ["## Defaults of the built-in scenarios", "",
            "The keys each built-in scenario's file sets to a value other than the schema",
            "default (every other key keeps the value above).", "",
            "| key | schema | " + " | ".join(scen) + " |",
            "|---|---|" + "---|" * len(scen)]
    for r in rows:
        k = r["key"]
        if k == "scenario.name" or not any(per[s][k]["from_scenario"] for s in scen):
            continue
        vals = [_md(_code(per[s][k]["default"])) if per[s][k]["from_scenario"] else ""
                for s in scen]
        out.append(f"| `{k}` | {_md(_code(r['schema_default']))} | " + " | ".join(vals) + " |")
    out.append("")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m nldem.docs_gen",
                                 description="Regenerate docs/config.md from the config schema.")
    ap.add_argument("--out", type=Path, default=CONFIG_MD, help="file to write (default %(default)s)")
    ap.add_argument("--check", action="store_true",
                    help="write nothing; exit 1 if the file differs from what would be written")
    args = ap.parse_args(argv)
    text = config_markdown()
    if args.check:
        old = args.out.read_text(encoding="utf-8") if args.out.is_file() else None
        if old != text:
            print(f"{args.out} is out of date: run `python -m nldem.docs_gen`", file=sys.stderr)
            return 1
        return 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
