"""Typed errors of the planner core.

Every error names the offending field and the reason, so a caller (CLI, ROS node) can turn it
into a self-contained message without knowing where it was raised.
"""

from __future__ import annotations


class SuturePlannerError(Exception):
    """Base class of all planner errors."""


class InvalidInputError(SuturePlannerError, ValueError):
    """An input value is unusable: ``field`` says which one, ``reason`` says why."""

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


class CatalogError(InvalidInputError):
    """A needle catalogue (file, list or entry) is empty, malformed or inconsistent."""
