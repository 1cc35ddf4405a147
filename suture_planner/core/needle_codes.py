"""DIN-style needle codes (as B. Braun and Eickemeyer print them): shape and length from a code.

In this scheme a code such as ``HR 26`` starts with a letter for the curvature, may carry
further letters for the point and body, and then gives the needle's length along the curve in
mm (``HR 26``: a 1/2 circle needle 26 mm long). Curvature letters after DocCheck Flexikon
("Nadel"); see docs/catalog.md. Only circular needles can be planned, so the straight, ski,
fish-hook and progressive letters are recognised but refused.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

#: Curvature letter -> fraction of a circle (DIN letters, German initials).
CIRCLE_LETTERS: dict[str, float] = {"V": 0.25, "D": 0.375, "H": 0.5, "F": 0.625}
#: Curvature letters of needles that are not a circular arc.
NON_CIRCULAR_LETTERS: dict[str, str] = {"G": "straight", "K": "ski-shaped", "A": "fish-hook",
                                        "P": "progressive"}

_CODE = re.compile(r"^\s*([A-Za-z])([A-Za-z]*)\s*-?\s*(\d+(?:[.,]\d+)?)\s*([A-Za-z]*)\s*$")


@dataclass(frozen=True)
class DecodedCode:
    """What a DIN-style code says: the circle fraction and the length along the curve (mm)."""

    code: str
    shape: float
    arc_length_mm: float


class UndecodableCodeError(ValueError):
    """The code is not DIN-style, or names a needle that is not a circular arc."""


def decode_needle_code(code: str) -> DecodedCode:
    """Shape and arc length of a DIN-style code (``"HR 26"``, ``"DS 19"``, ``"HR 37S"``).

    Raises :class:`UndecodableCodeError` with the reason when the code does not follow the scheme.
    """
    match = _CODE.match(code or "")
    if not match:
        raise UndecodableCodeError(f"{code!r} is not a DIN-style code (letters, then the "
                                   "length in mm)")
    letter = match.group(1).upper()
    if letter in NON_CIRCULAR_LETTERS:
        raise UndecodableCodeError(f"{code!r} is a {NON_CIRCULAR_LETTERS[letter]} needle "
                                   f"({letter}); only circular needles can be planned")
    if letter not in CIRCLE_LETTERS:
        known = ", ".join(f"{k} = {v:g}" for k, v in CIRCLE_LETTERS.items())
        raise UndecodableCodeError(f"{code!r} starts with {letter!r}, not a DIN curvature "
                                   f"letter ({known})")
    length = float(match.group(3).replace(",", "."))
    if length <= 0.0:
        raise UndecodableCodeError(f"{code!r} gives a length of {length:g} mm")
    return DecodedCode(code.strip(), CIRCLE_LETTERS[letter], length)
