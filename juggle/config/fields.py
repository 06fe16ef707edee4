"""Typed settings: declare a field with its default, doc and range, validate raw YAML against it.

A configuration section is a frozen dataclass whose fields are declared with :func:`setting`::

    @dataclass(frozen=True)
    class ControlConfig:
        rate_hz: float = setting(500.0, "Control loop rate [Hz].", gt=0)

:func:`build` turns a nested ``dict`` (parsed YAML) into such a dataclass tree. Every problem is
a :class:`ConfigError` that names the dotted key, the bad value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypeVar, Union

from juggle.errors import JuggleError

T = TypeVar("T")


class ConfigError(JuggleError):
    """A configuration file, key, type or value is wrong. The message names the dotted key."""


@dataclass(frozen=True)
class Constraint:
    """Range and shape constraints of one setting."""

    ge: float | None = None  # value >= ge
    gt: float | None = None  # value > gt
    le: float | None = None  # value <= le
    lt: float | None = None  # value < lt
    length: int | None = None  # exact length of a tuple
    min_length: int | None = None  # minimum length of a tuple
    choices: tuple[str, ...] | None = None  # allowed strings

    def describe(self) -> str:
        """Human-readable summary, e.g. '> 0, length 4'."""
        parts = []
        for op, bound in ((">=", self.ge), (">", self.gt), ("<=", self.le), ("<", self.lt)):
            if bound is not None:
                parts.append(f"{op} {bound:g}")
        if self.length is not None:
            parts.append(f"length {self.length}")
        if self.min_length is not None:
            parts.append(f"at least {self.min_length} items")
        if self.choices is not None:
            parts.append("one of " + ", ".join(self.choices))
        return ", ".join(parts)


def join_key(prefix: str, name: str) -> str:
    """The dotted key of setting ``name`` in the section at ``prefix`` ('' at the root)."""
    return f"{prefix}.{name}" if prefix else name


def setting(default: Any, doc: str, **constraint: Any) -> Any:
    """Declare a dataclass field with its one default, its documentation and its constraints."""
    meta = {"doc": doc, "constraint": Constraint(**constraint)}
    if isinstance(default, list):
        raise TypeError("use tuples for sequence defaults (settings are immutable)")
    return dataclasses.field(default=default, metadata=meta)


def section(cls: type[T], doc: str) -> Any:
    """Declare a nested section field (its default is the section's own defaults)."""
    return dataclasses.field(default_factory=cls, metadata={"doc": doc, "section": True})


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if tp is float:
        return "number"
    if tp is int:
        return "integer"
    if tp is bool:
        return "true/false"
    if tp is str:
        return "string"
    if origin is tuple:
        args = typing.get_args(tp)
        inner = _type_name(args[0])
        return f"list of {inner}s" if not inner.startswith("list") else f"list of {inner}"
    if origin in (Union, types.UnionType):
        names = [_type_name(a) for a in typing.get_args(tp) if a is not type(None)]
        return " or ".join(names) + " or null"
    if dataclasses.is_dataclass(tp):
        return "mapping"
    return str(tp)


def type_name(tp: Any) -> str:
    """The user-facing name of a setting's type, e.g. 'list of numbers'."""
    return _type_name(tp)


def _show(value: Any) -> str:
    text = repr(plain(value))
    return text if len(text) <= 80 else text[:77] + "..."


def _coerce(tp: Any, value: Any, key: str) -> Any:
    """Convert a YAML value to ``tp`` or raise ConfigError naming ``key``."""
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _coerce(args[0], value, key)
    name = _type_name(tp)
    article = "an" if name[0] in "aeiou" else "a"
    bad = ConfigError(f"{key} = {_show(value)}: expected {article} {name}")
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise bad
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad
        if not math.isfinite(value):
            raise ConfigError(f"{key} = {_show(value)}: expected a finite number")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise bad
        return value
    if tp is str:
        if not isinstance(value, str):
            raise bad
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise bad
        (inner,) = typing.get_args(tp)[:1]
        return tuple(_coerce(inner, v, f"{key}[{i}]") for i, v in enumerate(value))
    raise TypeError(f"unsupported setting type {tp!r} at {key}")  # a schema bug, not user input


def _check(value: Any, c: Constraint, key: str) -> None:
    if value is None:
        return
    if isinstance(value, tuple):
        if c.length is not None and len(value) != c.length:
            raise ConfigError(
                f"{key} = {_show(value)}: expected {c.length} items, got {len(value)}"
            )
        if c.min_length is not None and len(value) < c.min_length:
            raise ConfigError(
                f"{key} = {_show(value)}: expected at least {c.min_length} items"
            )
        for i, v in enumerate(value):
            if not isinstance(v, tuple):
                _check_scalar(v, c, f"{key}[{i}]")
        return
    _check_scalar(value, c, key)


def _check_scalar(value: Any, c: Constraint, key: str) -> None:
    if c.choices is not None and value not in c.choices:
        raise ConfigError(f"{key} = {_show(value)}: must be one of {', '.join(c.choices)}")
    if not isinstance(value, int | float) or isinstance(value, bool):
        return
    checks = (
        (c.ge, lambda b: value >= b, ">="),
        (c.gt, lambda b: value > b, ">"),
        (c.le, lambda b: value <= b, "<="),
        (c.lt, lambda b: value < b, "<"),
    )
    for bound, ok, op in checks:
        if bound is not None and not ok(bound):
            raise ConfigError(f"{key} = {_show(value)}: must be {op} {bound:g}")


def build(cls: type[T], data: Any, prefix: str = "") -> T:
    """Validate ``data`` (a mapping from YAML) against section ``cls`` and build it.

    Missing keys take their defaults; unknown keys, wrong types and out-of-range values raise
    :class:`ConfigError` with the dotted key.
    """
    where = prefix or "the top level"
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix or 'configuration'} = {_show(data)}: expected a mapping")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = [k for k in data if k not in fields]
    if unknown:
        key = f"{prefix}.{unknown[0]}" if prefix else str(unknown[0])
        raise ConfigError(
            f"unknown key '{key}': valid keys at {where} are {', '.join(sorted(fields))}"
        )
    values: dict[str, Any] = {}
    for name, f in fields.items():
        if name not in data:
            continue
        key = f"{prefix}.{name}" if prefix else name
        tp = hints[name]
        if f.metadata.get("section"):
            values[name] = build(tp, data[name], key)
            continue
        value = _coerce(tp, data[name], key)
        _check(value, f.metadata["constraint"], key)
        values[name] = value
    obj = cls(**values)
    validate = getattr(obj, "validate", None)
    if validate is not None:
        validate(prefix)
    return obj


def plain(value: Any) -> Any:
    """A section tree or setting value as plain YAML/JSON-friendly data (tuples become lists)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple):
        return [plain(x) for x in value]
    return value


@dataclass(frozen=True)
class SettingDoc:
    """One row of the configuration reference."""

    key: str
    type: str
    default: Any
    allowed: str
    doc: str


def describe(cls: type, prefix: str = "") -> list[SettingDoc]:
    """Every setting of a section tree with its dotted key, type, default, range and doc."""
    rows: list[SettingDoc] = []
    hints = typing.get_type_hints(cls)
    defaults = cls()
    for f in dataclasses.fields(cls):
        key = f"{prefix}.{f.name}" if prefix else f.name
        if f.metadata.get("section"):
            rows.extend(describe(hints[f.name], key))
            continue
        c: Constraint = f.metadata["constraint"]
        rows.append(
            SettingDoc(key, _type_name(hints[f.name]), plain(getattr(defaults, f.name)),
                       c.describe(), f.metadata["doc"])
        )
    return rows


def require_below(lo: tuple[float, ...], hi: tuple[float, ...], key_lo: str, key_hi: str) -> None:
    """ConfigError naming both settings unless every ``lo[i] < hi[i]``."""
    for i, (a, b) in enumerate(zip(lo, hi, strict=True)):
        if not a < b:
            raise ConfigError(f"{key_lo}[{i}] = {a:g} must be below {key_hi}[{i}] = {b:g}")


def check_polygon(key: str, polygon: Sequence[Sequence[float]]) -> None:
    """``polygon`` at setting ``key`` is a list of (x, y) vertices, counter-clockwise with a
    positive area (ConfigError naming the setting otherwise)."""
    for i, v in enumerate(polygon):
        if len(v) != 2:
            raise ConfigError(f"{key}[{i}] = {list(v)}: expected an (x, y) pair")
    area = 0.0
    n = len(polygon)
    for i in range(n):
        (x0, y0), (x1, y1) = polygon[i], polygon[(i + 1) % n]
        area += x0 * y1 - x1 * y0
    if area <= 0.0:
        raise ConfigError(
            f"{key}: the polygon must be counter-clockwise with a positive area "
            f"(signed area {0.5 * area:g} m^2)"
        )
