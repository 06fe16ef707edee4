"""Validation of typed settings: types, ranges, unknown keys, documentation."""

from dataclasses import dataclass

import pytest

from juggle.config import Config, ConfigError, describe, plain
from juggle.config.fields import build, section, setting


@dataclass(frozen=True)
class _Inner:
    rate: float = setting(10.0, "A rate [Hz].", gt=0)
    gains: tuple[float, ...] = setting((1.0, 2.0), "Two gains.", length=2, ge=0)
    mode: str = setting("a", "A mode.", choices=("a", "b"))
    count: int = setting(1, "A count.", ge=1)
    flag: bool = setting(False, "A flag.")
    maybe: float | None = setting(None, "Optional.", gt=0)


@dataclass(frozen=True)
class _Outer:
    inner: _Inner = section(_Inner, "Inner section.")


def test_defaults_when_empty():
    assert build(_Outer, {}) == _Outer()
    assert build(_Outer, None) == _Outer()


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"inner": {"rat": 1}}, "unknown key 'inner.rat': valid keys at inner are count, flag"),
        ({"innr": {}}, "unknown key 'innr': valid keys at the top level are inner"),
        ({"inner": {"rate": "fast"}}, "inner.rate = 'fast': expected a number"),
        ({"inner": {"rate": -1}}, "inner.rate = -1.0: must be > 0"),
        ({"inner": {"rate": True}}, "inner.rate = True: expected a number"),
        ({"inner": {"rate": float("nan")}}, "inner.rate = nan: expected a finite number"),
        ({"inner": {"gains": [1.0]}}, r"inner.gains = \[1.0\]: expected 2 items, got 1"),
        ({"inner": {"gains": [1.0, -2.0]}}, r"inner.gains\[1\] = -2.0: must be >= 0"),
        ({"inner": {"gains": 3}}, "inner.gains = 3: expected a list of numbers"),
        ({"inner": {"mode": "c"}}, "inner.mode = 'c': must be one of a, b"),
        ({"inner": {"count": 1.5}}, "inner.count = 1.5: expected an integer"),
        ({"inner": {"flag": "yes"}}, "inner.flag = 'yes': expected a true/false"),
        ({"inner": {"maybe": 0}}, "inner.maybe = 0.0: must be > 0"),
        ({"inner": 5}, "inner = 5: expected a mapping"),
    ],
)
def test_errors_name_key_value_and_allowed(data, message):
    with pytest.raises(ConfigError, match=message):
        build(_Outer, data)


def test_coercions():
    cfg = build(_Outer, {"inner": {"rate": 5, "count": 3.0, "maybe": 2}})
    assert cfg.inner.rate == 5.0 and isinstance(cfg.inner.rate, float)
    assert cfg.inner.count == 3 and isinstance(cfg.inner.count, int)
    assert cfg.inner.maybe == 2.0


def test_every_setting_is_documented_and_its_default_validates():
    rows = describe(Config)
    assert len(rows) > 25
    for row in rows:
        assert row.doc.strip(), row.key
    assert build(Config, plain(Config())) == Config()


def test_sequence_defaults_must_be_tuples():
    with pytest.raises(TypeError):
        setting([1.0], "mutable")
