"""Real suture needles: the :class:`NeedleSpec` type and catalogue loading/selection.

A catalogue is a CSV, YAML or JSON file (or a list of specs/dicts) with at least ``name``,
``shape`` (fraction of a circle, ``0.5`` or ``"1/2"``) and ``arc_length_mm`` per needle.
The built-in catalogue (``data/needles.csv``) lists only needles whose dimensions come from a
cited public source, given in its ``source`` column.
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

BUILTIN_CATALOG = "data/needles.csv"


@dataclass(frozen=True)
class NeedleSpec:
    """A circular suture needle: shape ``a_n`` (fraction of a circle) and arc length (mm)."""

    name: str
    manufacturer: str
    shape: float
    arc_length_mm: float
    point_type: str = ""
    body_type: str = ""
    code: str = ""
    source: str = ""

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

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name, "manufacturer": self.manufacturer, "code": self.code,
            "shape": self.shape, "arc_length_mm": self.arc_length_mm,
            "diameter_mm": self.diameter_mm, "point_type": self.point_type,
            "body_type": self.body_type, "source": self.source,
        }


CatalogSource = str | Path | Sequence[NeedleSpec | Mapping[str, Any]] | None


def parse_shape(value: Any, where: str) -> float:
    """Needle shape from ``0.5``, ``"0.5"`` or ``"1/2"``; must lie in (0, 1)."""
    try:
        if isinstance(value, str):
            shape = float(Fraction(value.strip()))
        elif isinstance(value, bool):
            raise TypeError
        else:
            shape = float(value)
    except (TypeError, ValueError, ZeroDivisionError):
        raise CatalogError(f"{where}.shape", f"not a number or fraction: {value!r}") from None
    if not (math.isfinite(shape) and 0.0 < shape < 1.0):
        raise CatalogError(f"{where}.shape", f"must be a fraction of a circle in (0, 1), got "
                                             f"{value!r}")
    return shape


def needle_from_mapping(entry: Mapping[str, Any], where: str) -> NeedleSpec:
    """Build a validated :class:`NeedleSpec` from one catalogue record."""
    if not isinstance(entry, Mapping):
        raise CatalogError(where, f"must be a mapping with name, shape, arc_length_mm; got "
                                  f"{type(entry).__name__}")
    for key in ("name", "shape", "arc_length_mm"):
        if entry.get(key) in (None, ""):
            raise CatalogError(f"{where}.{key}", "missing")
    name = str(entry["name"]).strip()
    if not name:
        raise CatalogError(f"{where}.name", "must not be blank")
    where = f"{where} ({name})"
    try:
        arc_length = float(entry["arc_length_mm"])
    except (TypeError, ValueError):
        raise CatalogError(f"{where}.arc_length_mm",
                           f"not a number: {entry['arc_length_mm']!r}") from None
    if not (math.isfinite(arc_length) and arc_length > 0.0):
        raise CatalogError(f"{where}.arc_length_mm", f"must be finite and > 0, got {arc_length!r}")
    return NeedleSpec(
        name=name,
        manufacturer=str(entry.get("manufacturer") or ""),
        shape=parse_shape(entry["shape"], where),
        arc_length_mm=arc_length,
        point_type=str(entry.get("point_type") or ""),
        body_type=str(entry.get("body_type") or ""),
        code=str(entry.get("code") or ""),
        source=str(entry.get("source") or ""),
    )


def _records_from_file(path: Path) -> list[Any]:
    if not path.is_file():
        raise CatalogError("catalog", f"file not found: {path}")
    suffix = path.suffix.lower()
    text = path.read_text(encoding="utf-8")
    try:
        if suffix == ".csv":
            return list(csv.DictReader(text.splitlines()))
        if suffix == ".json":
            data = json.loads(text)
        elif suffix in (".yaml", ".yml"):
            import yaml  # only needed for YAML catalogues

            data = yaml.safe_load(text)
        else:
            raise CatalogError("catalog", f"unknown file type {suffix!r} of {path} "
                                          "(use .csv, .yaml, .yml or .json)")
    except (json.JSONDecodeError, ValueError) as exc:
        if isinstance(exc, CatalogError):
            raise
        raise CatalogError("catalog", f"cannot parse {path}: {exc}") from None
    except Exception as exc:  # yaml.YAMLError has no common base with the stdlib errors
        raise CatalogError("catalog", f"cannot parse {path}: {exc}") from None
    if isinstance(data, Mapping) and "needles" in data:
        data = data["needles"]
    if not isinstance(data, list):
        raise CatalogError("catalog", f"{path} must hold a list of needles (or {{needles: "
                                      "[...]}})")
    return data


def load_catalog(source: CatalogSource = None) -> tuple[NeedleSpec, ...]:
    """Load and validate a catalogue: built-in (``None``), a file path, or a list of needles."""
    if source is None:
        return _builtin_catalog()
    if isinstance(source, (str, Path)):
        records = _records_from_file(Path(source))
        label = str(source)
    elif isinstance(source, Sequence):
        records = source
        label = "catalog"
    else:
        raise CatalogError("catalog", f"must be a path or a list of needles, got "
                                      f"{type(source).__name__}")
    return _validated(records, label)


@lru_cache(maxsize=1)
def _builtin_catalog() -> tuple[NeedleSpec, ...]:
    text = resources.files("suture_planner.core").joinpath(BUILTIN_CATALOG).read_text("utf-8")
    return _validated(csv.DictReader(text.splitlines()), "builtin catalog")


def _validated(records: Iterable[Any], label: str) -> tuple[NeedleSpec, ...]:
    needles = tuple(
        entry if isinstance(entry, NeedleSpec) else needle_from_mapping(entry, f"{label}[{i}]")
        for i, entry in enumerate(records)
    )
    if not needles:
        raise CatalogError("catalog", f"{label} contains no needles")
    names = [needle.name.casefold() for needle in needles]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise CatalogError("catalog", f"duplicate needle names in {label}: {duplicates}")
    return needles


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
