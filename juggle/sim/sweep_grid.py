"""A generic sweep grid: ``juggle sweep --grid KEY=V1,V2,... [--grid ...]`` over any settings.

Each ``--grid`` is one axis. KEY is a setting's dotted path, as for ``--set`` (``control.kp``,
``planner.jerk_weight``, ``partner.timing_sigma``...), or one of the session keys of
:class:`SessionKeys`: ``frequency`` (partner throws toward the robot per second [Hz]),
``collisions`` (ball-ball collisions in the simulation) and ``balls`` (balls in play). Every
value is parsed as for ``--set`` (YAML: ``0.5``, ``true``, ``[200,200,100,100]``; commas inside
brackets or quotes do not split) and validated through the configuration before anything runs,
so a wrong key, type or range is a :class:`GridError` naming the axis, the setting, the bad
value and what is allowed.

The points are the cartesian product of the axes in the order given (the last axis varies
fastest). What an axis does not set comes from the configuration with the point's settings
applied: the ball count is ``balls_for(frequency, partner.cycle_time)`` with a frequency axis
(as in the default sweep), else ``balls.count``; the frequency without a frequency axis is
:func:`juggle.sim.partner.default_frequency` of the ball count (as ``juggle sim`` runs it);
collisions ``sim.collisions``; collision-aware throwing ``planner.avoid_collisions``. Seeds as
in the default sweep: points that differ only in other keys than the frequency share the
partner script, ``sim.seed`` + the index of the point's frequency on its axis (0 without one).
"""

from __future__ import annotations

import itertools
import re
import typing
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

from juggle.config import Config, plain
from juggle.config.fields import ConfigError, build, setting
from juggle.config.loader import parse_override, set_path
from juggle.config.schema import BallsConfig
from juggle.errors import JuggleError
from juggle.sim.sweep import SweepPoint, balls_for, format_value

_BALLS = next(f for f in fields(BallsConfig) if f.name == "count").metadata["constraint"]


@dataclass(frozen=True)
class SessionKeys:
    """The grid's session keys: what a point's session runs, beside its settings (their
    declarations validate grid values as the configuration validates its own)."""

    frequency: float = setting(0.82, "Partner throws toward the robot per second [Hz].", gt=0)
    collisions: bool = setting(True, "Ball-ball collisions in the simulation.")
    balls: int = setting(3, "Balls in play.", ge=_BALLS.ge, le=_BALLS.le)


SESSION_KEYS = tuple(f.name for f in fields(SessionKeys))


class GridError(JuggleError):
    """A ``--grid`` axis is malformed, or one of its values is not allowed; the message names
    the axis, the key, the bad value and what is allowed."""


@dataclass(frozen=True)
class GridAxis:
    """One ``--grid`` axis: the key (a session key or a setting's dotted path) and its values,
    validated and converted (a number setting's ``1`` is ``1.0``; lists are tuples)."""

    key: str
    values: tuple[Any, ...]

    @property
    def is_setting(self) -> bool:
        """A configuration setting (not a session key)."""
        return self.key not in SESSION_KEYS


def split_values(raw: str) -> list[str]:
    """``V1,V2,...`` split at the commas outside brackets, braces and quotes."""
    out, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(raw):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(raw[start:i])
            start = i + 1
    out.append(raw[start:])
    return [v.strip() for v in out]


def _tuples(value: Any) -> Any:
    """Lists as tuples, at every depth (grid values are hashable)."""
    if isinstance(value, list | tuple):
        return tuple(_tuples(v) for v in value)
    return value


def with_settings(cfg: Config, settings: Iterable[tuple[str, Any]]) -> Config:
    """``cfg`` with each (dotted key, value) setting applied, validated as
    :func:`juggle.config.load_config` validates a file (:class:`ConfigError` naming the key
    if one is not allowed). Only the sections it changes are built again (then the checks
    across sections), as a whole configuration takes some 35 ms to build."""
    settings = list(settings)
    if not settings:
        return cfg
    hints = typing.get_type_hints(Config)
    data: dict[str, Any] = {}
    for key, value in settings:
        top = key.split(".", 1)[0]
        if top not in hints:
            return build(Config, {top: {}})  # raises: names the unknown key
        data.setdefault(top, plain(getattr(cfg, top)))
        set_path(data, key.split("."), plain(value))
    out = replace(cfg, **{top: build(hints[top], d, top) for top, d in data.items()})
    out.validate("")
    return out


def _get(cfg: Config, key: str) -> Any:
    node: Any = cfg
    for part in key.split("."):
        node = getattr(node, part)
    return node


def parse_axis(text: str, cfg: Config) -> GridAxis:
    """One ``KEY=V1,V2,...`` axis, every value validated against ``cfg`` (a setting) or
    :class:`SessionKeys` (a session key)."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    where = f"--grid {text}"
    if not sep or not key or not raw.strip():
        raise GridError(f"{where}: expected KEY=V1,V2,..., e.g. planner.jerk_weight=0.01,0.1")
    if key not in SESSION_KEYS and ("." not in key or any(not p for p in key.split("."))):
        raise GridError(f"{where}: '{key}' is neither a session key ({', '.join(SESSION_KEYS)})"
                        " nor a setting's dotted path (as for --set, e.g. control.kp)")
    values: list[Any] = []
    for item in split_values(raw):
        if not item:
            raise GridError(f"{where}: an empty value (expected V1,V2,...)")
        _, value = parse_override(f"{key}={item}")
        try:
            if key in SESSION_KEYS:
                value = getattr(build(SessionKeys, {key: value}), key)
            else:
                value = _get(with_settings(cfg, [(key, value)]), key)
        except ConfigError as exc:
            raise GridError(f"{where}: {exc}") from None
        value = _tuples(value)
        if value in values:
            raise GridError(f"{where}: {format_value(value)} is given twice")
        values.append(value)
    return GridAxis(key, tuple(values))


def parse_grid(texts: Iterable[str], cfg: Config) -> tuple[GridAxis, ...]:
    """Every ``--grid`` axis, validated (:class:`GridError` for a bad axis or value, or a key
    given twice)."""
    axes: list[GridAxis] = []
    for text in texts:
        axis = parse_axis(text, cfg)
        if any(a.key == axis.key for a in axes):
            raise GridError(f"--grid {text}: '{axis.key}' has an axis already (one --grid "
                            "per key)")
        axes.append(axis)
    return tuple(axes)


def grid_points(cfg: Config, axes: Sequence[GridAxis], quick: bool = False) -> list[SweepPoint]:
    """The points of a grid: the cartesian product of ``axes`` in their order, each with its
    (key, value) pairs as ``overrides`` and its position as ``index``; ``sweep.throws``
    (``--quick``: ``sweep.quick_throws``) throws each, as the point's settings say.
    :class:`GridError` names a combination of values that the configuration does not allow
    (checks across settings)."""
    from juggle.sim.partner import default_frequency

    freq_axis = next((a for a in axes if a.key == "frequency"), None)
    configs: dict[tuple[tuple[str, Any], ...], Config] = {}
    points = []
    for index, combo in enumerate(itertools.product(*(a.values for a in axes))):
        pairs = tuple((a.key, v) for a, v in zip(axes, combo, strict=True))
        settings = tuple((k, v) for k, v in pairs if k not in SESSION_KEYS)
        if settings not in configs:
            try:
                configs[settings] = with_settings(cfg, settings)
            except ConfigError as exc:  # each value is allowed, this combination is not
                shown = ", ".join(f"{k}={format_value(v)}" for k, v in settings)
                raise GridError(f"--grid point {shown}: {exc}") from None
        c = configs[settings]
        given = dict(pairs)
        frequency = given.get("frequency")
        if "balls" in given:
            balls = int(given["balls"])
        elif frequency is not None:
            balls = balls_for(frequency, c.partner.cycle_time)
        else:
            balls = c.balls.count
        if frequency is None:
            frequency = default_frequency(c, balls)
        seed = c.sim.seed + (0 if freq_axis is None else freq_axis.values.index(frequency))
        points.append(SweepPoint(
            float(frequency), bool(given.get("collisions", c.sim.collisions)), balls,
            c.sweep.quick_throws if quick else c.sweep.throws, seed,
            c.planner.avoid_collisions, pairs, index))
    return points


def slug(point: SweepPoint, limit: int = 160) -> str:
    """A readable file-name part for a grid point: its ``key=value`` pairs joined by ``,``,
    other characters than letters, digits and ``._=+,-`` as ``~``, cut to ``limit``
    characters (the point's index before it keeps file names unique)."""
    text = ",".join(f"{k}={format_value(v)}" for k, v in point.overrides)
    return re.sub(r"[^A-Za-z0-9._=+,-]", "~", text)[:limit]
