"""Errors of the condition library."""

from __future__ import annotations


class ConditionError(ValueError):
    """An unknown condition name, or a condition that cannot be made for this scene."""


class ShadowContrastError(ConditionError):
    """No shadow placement kept the paper clearly darker than the shadowed floor around it."""
