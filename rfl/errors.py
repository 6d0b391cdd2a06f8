"""Exceptions raised by rfl, each naming what was wrong."""

from __future__ import annotations


class RflError(Exception):
    """Base class of every error rfl raises on purpose."""


class ConfigError(RflError, ValueError):
    """A configuration value is missing, unknown or out of range.

    Attributes:
        key: the dotted config key at fault, e.g. ``"uncertainty.eval.pos"``.
        reason: what is wrong with it.
    """

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        self.reason = message
        super().__init__(f"config key '{key}': {message}")
