"""Configuration schema, loading, overrides and validation."""
import math

import pytest
import tomllib
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nldem.errors import ConfigError
from nldem.io.config import (
    Config,
    apply_overrides,
    dump_config,
    load_config,
    parse_override,
    resolve_defaults,
    validate_config,
)
from nldem.io.schema import SCHEMA, Field, FloatList, format_schema


def test_defaults_complete_and_valid():
    cfg = resolve_defaults()
    assert isinstance(cfg, Config) and isinstance(cfg, dict)
    for key, field in SCHEMA.items():
        assert cfg.get_path(key) == field.default, key
    assert cfg["loading"]["velocity"] == 0.05
    assert cfg.get_path("material.young_modulus") == 40e9
    assert cfg.get_path("failure.params") == {}
    assert cfg.get_path("nope.key", None) is None
    with pytest.raises(KeyError):
        cfg.get_path("loading.nope")
    assert format_schema().count("\n") == len(SCHEMA) - 1


def test_builtin_name_and_overrides():
    cfg = load_config("ucs", overrides=["specimen.count=4000", "bonds.shear_term=false",
                                         "material.poisson_ratio=0.3", "failure.surface=rankine",
                                         'failure.surface="mohr_coulomb"'])
    assert cfg["scenario"]["name"] == "ucs"
    assert cfg["specimen"]["count"] == 4000 and type(cfg["specimen"]["count"]) is int
    assert cfg["bonds"]["shear_term"] is False
    assert cfg["material"]["poisson_ratio"] == 0.3
    assert cfg["failure"]["surface"] == "mohr_coulomb"  # later override wins


def test_override_types():
    cfg = load_config("elastic", overrides=[
        "material.young_modulus=30000000000",    # int accepted for float, converted
        "specimen.size=[0.01, 0.02, 0.03]",
        "specimen.count=4e3",                     # integral float accepted for int
        "specimen.packing=packs/p1.npz",          # bare path string
        "specimen.cache_dir=2020",                # a str key keeps the raw text
        "failure.params.k=2.5",
        "failure.params={a = 1, b = 2.0}",
        "failure.params.c=3",
        "specimen.seed = 7 ",
    ])
    assert cfg.get_path("material.young_modulus") == 3e10
    assert type(cfg.get_path("material.young_modulus")) is float
    assert cfg.get_path("specimen.size") == [0.01, 0.02, 0.03]
    assert cfg.get_path("specimen.count") == 4000
    assert cfg.get_path("specimen.packing") == "packs/p1.npz"
    assert cfg.get_path("specimen.cache_dir") == "2020"
    assert cfg.get_path("failure.params") == {"a": 1.0, "b": 2.0, "c": 3.0}
    assert cfg.get_path("specimen.seed") == 7


def test_override_mapping():
    cfg = load_config({"loading": {"velocity": 0.2}}, overrides={"specimen.count": 100})
    assert cfg.get_path("loading.velocity") == 0.2 and cfg.get_path("specimen.count") == 100


@pytest.mark.parametrize("item, match", [
    ("specimen.count", "expected KEY=VALUE"),
    ("=3", "missing key"),
    ("bonds=1", "'bonds' is a table"),
    ("velocity=1", r"^unknown config key 'velocity'; did you mean 'loading.velocity'\?$"),
    ("loading.velocty=0.1", r"unknown config key 'loading.velocty'.*did you mean 'loading.velocity'"),
    ("lodaing.velocity=0.1", r"unknown table 'lodaing'.*did you mean 'loading.velocity'"),
    ("loading.velocity=-0.1", r"^loading.velocity = -0.1: must be > 0 m/s$"),
    ("loading.velocity=0", r"must be > 0 m/s"),
    ("loading.velocity=fast", r'loading.velocity = "fast": expected a number'),
    ("loading.velocity=true", r"loading.velocity = true: expected a number"),
    ("bonds.shear_term=1", r"bonds.shear_term = 1: expected a boolean"),
    ("specimen.count=12.5", r"specimen.count = 12.5: expected an integer"),
    ("specimen.count=true", r"specimen.count = true: expected an integer"),
    ("specimen.count=5", r"specimen.count = 5: must be >= 10"),
    ("material.poisson_ratio=0.5", r"must be in \[0, 0.5\)"),
    ("failure.friction_angle=90", r"failure.friction_angle = 90: must be in \[0, 90\) deg"),
    ("stop.drop_fraction=1", r"must be in \(0, 1\)"),
    ("scenario.name=usc", r"must be one of .*did you mean \"ucs\""),
    ("specimen.size=[1, 2]", r"specimen.size = .*expected a list of 3 numbers"),
    ("specimen.size=[1, -2, 3]", r"element 1 must be > 0 m"),
    ("material.density=inf", r"finite"),
    ("material.density=nan", r"finite"),
    ("failure.params.k=abc", r"failure.params.k"),
    ("failure.params=3", r"failure.params = 3: expected a table"),
    ("specimen.count=100000000000000000000", r"specimen.count"),
])
def test_bad_overrides(item, match):
    with pytest.raises(ConfigError, match=match):
        load_config("elastic", overrides=[item])


def test_file_source_and_errors(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('[scenario]\nname = "bts"\n[specimen]\ncount = 500\n[failure.params]\nk = 2\n')
    cfg = load_config(p, overrides=["specimen.count=600"])
    assert cfg.get_path("scenario.name") == "bts"
    assert cfg.get_path("specimen.count") == 600          # override beats file
    assert cfg.get_path("failure.params") == {"k": 2.0}
    assert cfg.get_path("loading.velocity") == 0.05        # default fills the rest
    assert load_config(str(p)).get_path("specimen.count") == 500

    bad = tmp_path / "bad.toml"
    bad.write_text("[loading]\nvelocity = \n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config(bad)
    bad.write_text("[loading]\nvelocty = 1.0\n")
    with pytest.raises(ConfigError, match="did you mean 'loading.velocity'"):
        load_config(bad)
    bad.write_text("[lodaing]\nvelocity = 1.0\n")
    with pytest.raises(ConfigError, match="unknown table 'lodaing'.*did you mean 'loading.velocity'"):
        load_config(bad)
    bad.write_text("loading = 3\n")
    with pytest.raises(ConfigError, match=r"loading = 3: expected a table"):
        load_config(bad)
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match="unknown scenario 'ucss'.*did you mean 'ucs'"):
        load_config("ucss")


def test_dict_source_not_mutated_and_overrides_pure():
    src = {"specimen": {"count": 100}}
    cfg = load_config(src)
    assert src == {"specimen": {"count": 100}}
    cfg2 = apply_overrides(cfg, ["specimen.count=200"])
    assert cfg.get_path("specimen.count") == 100 and cfg2.get_path("specimen.count") == 200
    # partial validation without defaults
    assert validate_config({"loading": {"velocity": 1}}) == {"loading": {"velocity": 1.0}}


def test_dump_round_trip(tmp_path):
    cfg = load_config("shear", overrides=["failure.params.k=1.5", "specimen.shape=box"])
    out = dump_config(cfg, tmp_path / "config.toml")
    with open(out, "rb") as f:
        data = tomllib.load(f)
    assert data == dict(cfg)
    assert load_config(out) == cfg
    assert not [p for p in tmp_path.iterdir() if p.name != "config.toml"]  # no temp files left


def test_field_messages_with_units():
    f = Field(float, 1.0, "m/s", min=0, min_exclusive=True)
    with pytest.raises(ConfigError, match=r"^x.v = -0.1: must be > 0 m/s$"):
        f.validate("x.v", -0.1)
    g = Field(FloatList(), [1.0], "m", min=0)
    assert g.validate("x.l", [1, 2.5, 3]) == [1.0, 2.5, 3.0]  # free length
    with pytest.raises(ConfigError, match="expected a list"):
        g.validate("x.l", "abc")


# ---- fuzz: nothing but ConfigError ----------------------------------------------------------
_keys = list(SCHEMA) + ["loading.velocty", "lodaing.velocity", "failure.params.k", "x", "a.b.c", ""]
_scalars = st.one_of(
    st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=8),
    st.integers(min_value=-(10**30), max_value=10**30), st.binary(max_size=4),
)
_values = st.recursive(_scalars, lambda c: st.one_of(st.lists(c, max_size=4),
                                                     st.dictionaries(st.text(max_size=5), c, max_size=4)),
                       max_leaves=10)
_table_names = st.sampled_from(sorted({k.split(".")[0] for k in SCHEMA}) + ["lodaing", "x"])
_leaf_names = st.sampled_from(sorted({k.split(".", 1)[1] for k in SCHEMA}) + ["velocty", "params"])
_configs = st.dictionaries(
    st.one_of(_table_names, st.text(max_size=5), st.integers()),
    st.one_of(st.dictionaries(st.one_of(_leaf_names, st.text(max_size=5)), _values, max_size=5), _values),
    max_size=5,
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_configs)
def test_fuzz_dicts_only_config_error(data):
    try:
        cfg = load_config(data)
    except ConfigError:
        return
    # a config that loaded is complete and self-consistent
    assert set(cfg.flat()) == set(SCHEMA)
    assert load_config(cfg) == cfg


_override_text = st.one_of(
    st.text(max_size=30),
    st.builds(lambda k, v: f"{k}={v}", st.sampled_from(_keys),
              st.one_of(st.text(max_size=15), st.integers().map(str), st.floats().map(repr),
                        st.sampled_from(["true", "false", "[1,2,3]", "[1, 2", "{a=1}", '"x"', "inf",
                                         "nan", "1979-05-27", "[[1]]", "'''", "1e999", "0x10"]))),
)


@settings(max_examples=400, deadline=None)
@given(st.lists(_override_text, max_size=4))
def test_fuzz_overrides_only_config_error(items):
    try:
        cfg = load_config("elastic", overrides=items)
    except ConfigError:
        return
    for key, field in SCHEMA.items():
        v = cfg.get_path(key)
        assert field.validate(key, v) == v
        if isinstance(v, float):
            assert math.isfinite(v)


def test_parse_override_returns_key_value():
    assert parse_override("specimen.count=4000") == ("specimen.count", 4000)
    assert parse_override("failure.surface=rankine") == ("failure.surface", "rankine")
    assert parse_override("failure.params.k=1") == ("failure.params", {"k": 1})


@settings(max_examples=200, deadline=None)
@given(st.one_of(st.text(max_size=40), st.integers(), st.none(), st.lists(st.integers(), max_size=2)))
def test_fuzz_sources_only_config_error(source):
    try:
        load_config(source)
    except ConfigError:
        pass
