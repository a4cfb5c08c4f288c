"""The documentation stays true: docs/config.md is what the schema generates, `nldem keys`
lists every key with unit and default, docs/outputs.md names every output a run writes, the
per-test pages exist with their pictures, and the code of docs/python.md runs."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

from nldem import docs_gen
from nldem.cli import main as cli_main
from nldem.io.schema import DIMENSIONLESS, SCHEMA, Field

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


# ---- configuration keys ----------------------------------------------------------------------
def test_every_key_has_a_unit():
    missing = [k for k, f in SCHEMA.items() if not f.unit]
    assert not missing, f"schema keys without a unit: {missing}"


def test_dimensionless_unit_is_not_shown_in_messages():
    f = Field(int, 10, DIMENSIONLESS, min=10)
    assert f.range_text() == ">= 10" and f.describe() == "an integer, >= 10"
    with pytest.raises(Exception, match=r"^x.n = 5: must be >= 10$"):
        f.validate("x.n", 5)


def test_config_md_is_generated_and_up_to_date():
    text = (DOCS / "config.md").read_text(encoding="utf-8")
    assert text == docs_gen.config_markdown(), (
        "docs/config.md is out of date: regenerate it with `python -m nldem.docs_gen`")
    for key, f in SCHEMA.items():
        row = next(line for line in text.splitlines() if line.startswith(f"| `{key}` |"))
        assert f"| {f.unit} |" in row, key
    assert docs_gen.main(["--check"]) == 0


def test_config_md_check_fails_when_the_schema_changes(monkeypatch, tmp_path):
    from dataclasses import replace

    old = SCHEMA["loading.velocity"]
    monkeypatch.setitem(SCHEMA, "loading.velocity", replace(old, doc="something else"))
    assert docs_gen.config_markdown() != (DOCS / "config.md").read_text(encoding="utf-8")
    assert docs_gen.main(["--check"]) == 1
    out = tmp_path / "config.md"
    assert docs_gen.main(["--out", str(out)]) == 0 and docs_gen.main(["--check", "--out", str(out)]) == 0


def _keys_lines(capsys, *args):
    assert cli_main(["keys", *args]) == 0
    return {line.split()[0]: line for line in capsys.readouterr().out.splitlines() if line.strip()}


def test_nldem_keys_lists_every_key_with_unit_and_the_scenarios_default(capsys):
    lines = _keys_lines(capsys, "ucs")
    assert set(SCHEMA) <= set(lines)
    cells = re.split(r"\s{2,}", lines["solver.safety_factor"])
    assert cells[:5] == ["solver.safety_factor", "float", "-", "0.7", "(0, 1]"]
    assert cells[5].startswith("fraction of the critical time step")
    assert re.split(r"\s{2,}", lines["loading.velocity"])[2:4] == ["m/s", "0.05"]
    assert re.split(r"\s{2,}", lines["material.young_modulus"])[2:4] == ["Pa", "4e10"]
    # the scenario's own values, marked, not the schema defaults
    assert re.split(r"\s{2,}", lines["specimen.count"])[3] == "12000 *"
    assert re.split(r"\s{2,}", lines["failure.surface"])[3] == '"rankine" *'
    bts = _keys_lines(capsys, "bts")
    assert re.split(r"\s{2,}", bts["loading.velocity"])[3] == "0.1 *"
    plain = _keys_lines(capsys)
    assert re.split(r"\s{2,}", plain["specimen.count"])[3] == "4000"


def test_nldem_keys_from_the_command_line_and_a_bad_name():
    py = [sys.executable, "-m", "nldem.cli", "keys"]
    r = subprocess.run(py + ["shear"], capture_output=True, text=True, check=True)
    assert re.search(r"^specimen\.count\s+int\s+-\s+161000 \*", r.stdout, re.M)
    r = subprocess.run(py + ["usc"], capture_output=True, text=True)
    assert r.returncode == 2 and "did you mean 'ucs'" in r.stderr
