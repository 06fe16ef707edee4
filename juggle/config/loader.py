"""Load a configuration: YAML file, then ``--set key.path=value`` overrides, then validation."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import yaml

from juggle.config.fields import ConfigError, build
from juggle.config.schema import Config

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_CONFIG = REPO_ROOT / "config" / "sim.yaml"


def default_config_path() -> Path | None:
    """``config/sim.yaml`` of the source tree, or None when running from an installed wheel."""
    return DEFAULT_CONFIG if DEFAULT_CONFIG.is_file() else None


def read_yaml(path: Path) -> dict[str, Any]:
    """Parse a YAML configuration file into a mapping (an empty file is an empty mapping)."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such configuration file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"{path}:{where}: not valid YAML: {problem}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of sections at the top level")
    return data


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split ``a.b.c=value`` into (["a", "b", "c"], value), the value parsed as YAML."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise ConfigError(f"--set {text!r}: expected key.path=value, e.g. control.rate_hz=250")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    return key.split("."), value


def apply_overrides(data: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """Return a copy of ``data`` with every ``key.path=value`` override applied."""
    out = _deep_copy(data)
    for text in overrides:
        path, value = parse_override(text)
        set_path(out, path, value, f"--set {text}: ")
    return out


def set_path(data: dict[str, Any], path: Sequence[str], value: Any, context: str = "") -> None:
    """Set ``value`` at the dotted ``path`` of the plain configuration ``data``, making
    sections on the way (:class:`ConfigError`, after ``context``, if a part of the path is a
    setting)."""
    node = data
    for depth, part in enumerate(path[:-1]):
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            where = ".".join(path[: depth + 1])
            raise ConfigError(f"{context}'{where}' is a setting, not a section")
        node = child
    node[path[-1]] = value


def _deep_copy(data: dict[str, Any]) -> dict[str, Any]:
    return {k: _deep_copy(v) if isinstance(v, dict) else v for k, v in data.items()}


def load_config(path: str | Path | None = None, overrides: Iterable[str] = ()) -> Config:
    """The validated configuration of ``path`` (default ``config/sim.yaml``) with overrides.

    Raises :class:`ConfigError` naming the dotted key, the bad value and what is allowed.
    """
    file = Path(path) if path is not None else default_config_path()
    data = read_yaml(file) if file is not None else {}
    data = apply_overrides(data, overrides)
    config = build(Config, data)
    if config.robot.model and file is not None and not Path(config.robot.model).is_absolute():
        # Resolve the model path against the configuration file's folder.
        resolved = (file.parent / config.robot.model).resolve()
        config = replace(config, robot=replace(config.robot, model=str(resolved)))
    return config
