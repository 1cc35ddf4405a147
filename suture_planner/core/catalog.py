"""Real suture needles: the :class:`NeedleSpec` type and catalogue loading/selection.

A catalogue is a CSV, YAML or JSON file (or a list of specs/dicts), one needle per row, with
``name``, ``shape`` (fraction of a circle: ``0.5``, ``"1/2"`` or ``"half"``) and
``arc_length_mm``; every other column (:data:`OPTIONAL_COLUMNS`) is optional. A row whose shape
or length is missing is decoded from a DIN-style ``code`` (``HR 26``) and says so
(``decoded``). The built-in catalogue (``data/needles.csv``) lists only needles whose numbers a
cited public source states (or, marked decoded, whose code a source shows); see docs/catalog.md.
"""

from __future__ import annotations

import csv
import json
import math
import reprlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

from suture_planner.core.errors import CatalogError
from suture_planner.core.needle_codes import UndecodableCodeError, decode_needle_code

BUILTIN_CATALOG = "data/needles.csv"
REQUIRED_COLUMNS: tuple[str, ...] = ("name", "shape", "arc_length_mm")
OPTIONAL_COLUMNS: tuple[str, ...] = ("manufacturer", "product", "code", "point_type",
                                     "body_type", "source", "note")
#: Words and suffixes accepted for a shape besides numbers and fractions.
SHAPE_WORDS: dict[str, str] = {"quarter": "1/4", "three-eighths": "3/8", "three eighths": "3/8",
                               "half": "1/2", "five-eighths": "5/8", "five eighths": "5/8"}


@dataclass(frozen=True)
class NeedleSpec:
    """A circular suture needle: shape ``a_n`` (fraction of a circle) and arc length (mm).

    ``decoded`` is True when shape and/or length come from the DIN-style ``code``, not from
    a stated figure.
    """

    name: str
    manufacturer: str
    shape: float
    arc_length_mm: float
    point_type: str = ""
    body_type: str = ""
    code: str = ""
    source: str = ""
    product: str = ""
    note: str = ""
    decoded: bool = False

    @property
    def arc_angle(self) -> float:
        """Central angle of the needle arc, ``2 pi a_n`` (rad)."""
        return 2.0 * math.pi * self.shape

    @property
    def diameter_mm(self) -> float:
        """Circle diameter ``d_c = L / (pi a_n)`` (mm)."""
        return self.arc_length_mm / (math.pi * self.shape)

    @property
    def radius_mm(self) -> float:
        return 0.5 * self.diameter_mm

    @property
    def geometry(self) -> tuple[float, float]:
        """``(shape, arc_length_mm)``: needles sharing it are planned once."""
        return (self.shape, self.arc_length_mm)

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name, "manufacturer": self.manufacturer, "product": self.product,
            "code": self.code, "shape": self.shape, "arc_length_mm": self.arc_length_mm,
            "diameter_mm": self.diameter_mm, "point_type": self.point_type,
            "body_type": self.body_type, "source": self.source, "note": self.note,
            "decoded": self.decoded,
        }


CatalogSource = str | Path | Sequence[NeedleSpec | Mapping[str, Any]] | None


def parse_shape(value: Any, where: str) -> float:
    """Needle shape from ``0.5``, ``"0.5"``, ``"1/2"``, ``"half"`` or ``"1/2 circle"``; must
    lie in (0, 1). ``where`` names the row in the error."""
    try:
        if isinstance(value, str):
            text = value.strip().casefold().removesuffix("circle").strip()
            shape = float(Fraction(SHAPE_WORDS.get(text, text)))
        elif isinstance(value, bool):
            raise TypeError
        else:
            shape = float(value)
    except (TypeError, ValueError, ZeroDivisionError):
        raise CatalogError(f"{where}, column shape",
                           f"not a number, fraction or word (1/2, 0.5, half): {value!r}") from None
    if not (math.isfinite(shape) and 0.0 < shape < 1.0):
        raise CatalogError(f"{where}, column shape",
                           f"must be a fraction of a circle in (0, 1), got {value!r}")
    return shape


def _text(entry: Mapping[str, Any], key: str) -> str:
    value = entry.get(key)
    return "" if value is None else str(value).strip()


def _arc_length(value: Any, where: str) -> float:
    """A stated arc length (mm), finite and > 0."""
    try:
        if isinstance(value, bool):
            raise TypeError
        arc_length = float(value)
    except (TypeError, ValueError):
        raise CatalogError(f"{where}, column arc_length_mm",
                           f"not a number: {value!r}") from None
    if not (math.isfinite(arc_length) and arc_length > 0.0):
        raise CatalogError(f"{where}, column arc_length_mm",
                           f"must be finite and > 0, got {value!r}")
    return arc_length


def _geometry(entry: Mapping[str, Any], where: str) -> tuple[float, float, bool]:
    """Shape and arc length as stated, the missing ones decoded from the code; and whether
    anything was decoded."""
    stated = {key: entry.get(key) for key in ("shape", "arc_length_mm")}
    missing = [key for key, value in stated.items() if value is None or str(value).strip() == ""]
    shape = parse_shape(stated["shape"], where) if "shape" not in missing else None
    length = _arc_length(stated["arc_length_mm"], where) if "arc_length_mm" not in missing \
        else None
    if not missing:
        return shape, length, False
    code = _text(entry, "code")
    if not code:
        raise CatalogError(f"{where}, column {missing[0]}",
                           "missing (and no DIN-style code to decode it from)")
    try:
        decoded = decode_needle_code(code)
    except UndecodableCodeError as exc:
        raise CatalogError(f"{where}, column {missing[0]}",
                           f"missing and the code cannot be decoded: {exc}") from None
    if shape is not None and not math.isclose(shape, decoded.shape):
        raise CatalogError(f"{where}, column shape", f"{stated['shape']!r} contradicts code "
                                                     f"{code!r} (shape {decoded.shape:g})")
    return (decoded.shape if shape is None else shape,
            decoded.arc_length_mm if length is None else length, True)


def needle_from_mapping(entry: Mapping[str, Any], where: str) -> NeedleSpec:
    """Build a validated :class:`NeedleSpec` from one catalogue row; ``where`` names the row
    in errors (``"stock.csv row 3"``), which then end with the column."""
    if not isinstance(entry, Mapping):
        raise CatalogError(where, f"must be a mapping with name, shape, arc_length_mm; got "
                                  f"{type(entry).__name__}")
    if None in entry:  # csv.DictReader's key for values beyond the header
        raise CatalogError(where, f"has more values than the header has columns: "
                                  f"{entry[None]!r}")
    name = _text(entry, "name")
    if not name:
        raise CatalogError(f"{where}, column name", "missing")
    where = f"{where}, name {name!r}"
    shape, arc_length, decoded = _geometry(entry, where)
    return NeedleSpec(
        name=name, manufacturer=_text(entry, "manufacturer"), shape=shape,
        arc_length_mm=arc_length, point_type=_text(entry, "point_type"),
        body_type=_text(entry, "body_type"), code=_text(entry, "code"),
        source=_text(entry, "source"), product=_text(entry, "product"),
        note=_text(entry, "note"), decoded=decoded,
    )


def _parse_text(text: str, suffix: str, path: Path) -> list[Any]:
    """Rows of a catalogue file's text; a syntax error becomes one line naming the file."""
    try:
        if suffix == ".csv":
            return list(csv.DictReader(text.splitlines()))
        if suffix == ".json":
            data = json.loads(text)
        else:
            import yaml  # only needed for YAML catalogues

            data = yaml.safe_load(text)
    except Exception as exc:  # csv.Error, json.JSONDecodeError, yaml.YAMLError: no common base
        detail = " ".join(str(exc).split())
        raise CatalogError("catalog", f"cannot parse {path}: {detail}") from None
    if isinstance(data, Mapping) and "needles" in data:
        data = data["needles"]
    if not isinstance(data, list):
        raise CatalogError("catalog", f"{path} must hold a list of needles (or {{needles: "
                                      "[...]}})")
    return data


def read_catalog_records(path: str | Path) -> list[Any]:
    """The raw rows of a catalogue file (CSV, YAML or JSON), unvalidated."""
    path = Path(path)
    if not path.is_file():
        raise CatalogError("catalog", f"file not found: {path}")
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".json", ".yaml", ".yml"):
        raise CatalogError("catalog", f"unknown file type {suffix!r} of {path} "
                                      "(use .csv, .yaml, .yml or .json)")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise CatalogError("catalog", f"cannot read {path}: {exc}") from None
    return _parse_text(text, suffix, path)


def load_catalog(source: CatalogSource = None) -> tuple[NeedleSpec, ...]:
    """Load and validate a catalogue: built-in (``None``), a file path, or a list of needles."""
    if source is None:
        return _builtin_catalog()
    if isinstance(source, (str, Path)):
        path = Path(source)
        return _validated(read_catalog_records(path), path.name,
                          csv_lines=path.suffix.lower() == ".csv")
    if isinstance(source, Sequence):
        return _validated(source, "catalog")
    raise CatalogError("catalog", f"must be a path or a list of needles, got "
                                  f"{type(source).__name__}")


@lru_cache(maxsize=1)
def _builtin_catalog() -> tuple[NeedleSpec, ...]:
    text = resources.files("suture_planner.core").joinpath(BUILTIN_CATALOG).read_text("utf-8")
    return _validated(list(csv.DictReader(text.splitlines())), "built-in catalogue",
                      csv_lines=True)


def _validated(records: Sequence[Any], label: str,
               csv_lines: bool = False) -> tuple[NeedleSpec, ...]:
    """Validated needles; rows are numbered from 1, and in a CSV also by their line (row 1
    is line 2, after the header)."""
    def where(row: int) -> str:
        return f"{label} row {row}" + (f" (line {row + 1})" if csv_lines else "")

    needles = tuple(
        entry if isinstance(entry, NeedleSpec) else needle_from_mapping(entry, where(i))
        for i, entry in enumerate(records, start=1)
    )
    if not needles:
        raise CatalogError("catalog", f"{label} contains no needles")
    first_row: dict[str, int] = {}
    for row, needle in enumerate(needles, start=1):
        key = needle.name.casefold()
        if key in first_row:
            raise CatalogError(f"{where(row)}, name {needle.name!r}, column name",
                               f"same name as row {first_row[key]}; names must be unique")
        first_row[key] = row
    return needles


def unknown_columns(records: Iterable[Any]) -> list[str]:
    """Columns of ``records`` that the catalogue does not read (typos show up here)."""
    known = set(REQUIRED_COLUMNS) | set(OPTIONAL_COLUMNS) | {"decoded", "diameter_mm"}
    found = {str(key) for entry in records if isinstance(entry, Mapping) for key in entry
             if key is not None}
    return sorted(found - known)


def select_needles(needles: Sequence[NeedleSpec], names: Iterable[str]) -> tuple[NeedleSpec, ...]:
    """The needles named in ``names`` (matched case-insensitively on name or code)."""
    chosen: list[NeedleSpec] = []
    for wanted in names:
        key = str(wanted).strip().casefold()
        matches = [n for n in needles if n.name.casefold() == key] or \
                  [n for n in needles if n.code and n.code.casefold() == key]
        if len(matches) != 1:
            known = ", ".join(n.name for n in needles)
            reason = "ambiguous" if matches else "unknown"
            raise CatalogError("needle_names", f"{reason} needle {reprlib.repr(wanted)}; "
                                               f"catalogue has: {known}")
        if matches[0] not in chosen:
            chosen.append(matches[0])
    if not chosen:
        raise CatalogError("needle_names", "no needle selected (empty list)")
    return tuple(chosen)


def nearest_needles(needles: Sequence[NeedleSpec], shape: float, diameter_mm: float,
                    count: int = 3) -> tuple[NeedleSpec, ...]:
    """Catalogue needles of ``shape`` closest in diameter to ``diameter_mm`` (closest first)."""
    same_shape = [n for n in needles if math.isclose(n.shape, shape, abs_tol=1e-9)]
    return tuple(sorted(same_shape, key=lambda n: abs(n.diameter_mm - diameter_mm))[:count])
