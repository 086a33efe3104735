"""The configuration you can discover: every key, its default, its unit and what it means.

One source: the schema beside the TOML parser (``crates/wsnav-io/src/config.rs``), which the
CLI, :func:`wsnav.run` and ``docs/config.md`` all read, so none of them can go stale.

>>> import wsnav
>>> cfg = wsnav.default_config()
>>> cfg["vehicle"]["track_m"], cfg["tuning"]["preset"], cfg["topics"]["wheels"] is None
(1.6, 'default', True)
>>> wsnav.default_config("paper")["tuning"]["yaw_rate_sigma_radps"]
0.01
>>> wsnav.describe_config()["vehicle.track_m"]
'rear track width (m)'
"""

from __future__ import annotations

from typing import Any, Dict, Literal, NamedTuple

from . import _wsnav

__all__ = ["ConfigKey", "config_keys", "config_markdown", "default_config", "describe_config"]

Preset = Literal["default", "paper"]


class ConfigKey(NamedTuple):
    """One key of the configuration: ``table.name``, its TOML type, unit ("" for none) and a
    one-line description."""

    table: str
    name: str
    type: str
    unit: str
    description: str


def default_config(preset: Preset = "default") -> Dict[str, Dict[str, Any]]:
    """The full configuration as nested dicts: every table, every key with its default, ``None``
    where a key has none (a topic found by message type, the origin taken from the first fix,
    the CAN table). ``preset="paper"`` gives the paper's tuning (section 6).

    ``run(drive, config=default_config())`` is the same as ``run(drive)``: ``None`` means "not
    set", and a table whose keys are all ``None`` is not set either. Change a value and pass it
    on, or take single tables: ``{"tuning": default_config("paper")["tuning"]}``.
    """
    return dict(_wsnav._default_config(preset))


def config_keys() -> Dict[str, ConfigKey]:
    """Every key as ``"table.key"`` -> :class:`ConfigKey`, in the file's order."""
    keys, _ = _wsnav._config_keys()
    return {f"{t}.{n}": ConfigKey(t, n, k, u, d) for t, n, k, u, d in keys}


def describe_config() -> Dict[str, str]:
    """Every key as ``"table.key"`` -> one line: its description and, in parentheses, its unit
    (none for unitless keys). See ``docs/config.md`` for the tables with types and defaults."""
    return {
        name: f"{k.description} ({k.unit})" if k.unit else k.description for name, k in config_keys().items()
    }


def config_markdown() -> str:
    """``docs/config.md``, as the parser's schema generates it."""
    return _wsnav._config_markdown()
