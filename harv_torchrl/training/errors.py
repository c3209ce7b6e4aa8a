"""Configuration errors: one line naming the bad value and what is allowed."""

from __future__ import annotations


class ConfigError(ValueError):
    """A configuration value that is out of range or unknown."""


def require(cond: bool, message: str) -> None:
    if not cond:
        raise ConfigError(message)
