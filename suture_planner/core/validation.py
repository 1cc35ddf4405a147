"""Checks of input values at the edge, in the caller's own units.

A ROS message or parameter is checked in SI (m, rad, s) before it is converted, the Python API
and the CLI in mm and rad, so an error always speaks the units the value was given in:
``tissue.wound_width: must be > 0 m, got -0.0055 m``. Every check raises
:class:`InvalidInputError` naming the field.
"""

from __future__ import annotations

import math

import numpy as np

from suture_planner.core.errors import InvalidInputError

#: A suture length above this many metres is no wound: it was most likely given in millimetres.
LARGEST_LENGTH_M = 0.2
#: A wound length below this many millimetres was most likely given in metres.
SMALLEST_WOUND_MM = 0.2


def _bound(relation: str, number: float, unit: str) -> str:
    """``must be > 0 m, got -0.0055 m`` (no unit for a pure number)."""
    unit = f" {unit}" if unit else ""
    return f"must be {relation}{unit}, got {number:g}{unit}"


def finite(field: str, value: object) -> float:
    """``value`` as a finite float, or InvalidInputError naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InvalidInputError(field, f"must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise InvalidInputError(field, f"must be finite, got {number!r}")
    return number


def positive(field: str, value: object, unit: str = "") -> float:
    """``value`` as a float > 0."""
    number = finite(field, value)
    if number <= 0.0:
        raise InvalidInputError(field, _bound("> 0", number, unit))
    return number


def non_negative(field: str, value: object, unit: str = "") -> float:
    """``value`` as a float >= 0."""
    number = finite(field, value)
    if number < 0.0:
        raise InvalidInputError(field, _bound(">= 0", number, unit))
    return number


def length_in_metres(field: str, value: object, *, allow_zero: bool = False) -> float:
    """A length given in metres: > 0 (or >= 0), and not so large it must be millimetres."""
    number = non_negative(field, value, "m") if allow_zero else positive(field, value, "m")
    if number > LARGEST_LENGTH_M:
        raise InvalidInputError(
            field, f"must be in metres, got {number:g} m (> {LARGEST_LENGTH_M:g} m); it looks "
                   f"like millimetres: {number:g} mm = {number / 1000.0:g} m")
    return number


def length_in_millimetres(field: str, value: object) -> float:
    """A wound length given in millimetres: > 0, and not so small it must be metres."""
    number = positive(field, value, "mm")
    if number < SMALLEST_WOUND_MM:
        raise InvalidInputError(
            field, f"must be in millimetres, got {number:g} mm (< {SMALLEST_WOUND_MM:g} mm); it "
                   f"looks like metres: {number:g} m = {number * 1000.0:g} mm")
    return number
