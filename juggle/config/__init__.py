"""Typed, validated configuration from YAML files with ``--set`` overrides."""

from juggle.config.fields import ConfigError, describe, plain
from juggle.config.loader import default_config_path, load_config
from juggle.config.schema import Config

__all__ = ["Config", "ConfigError", "default_config_path", "describe", "load_config", "plain"]
