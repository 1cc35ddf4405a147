"""Catalogue: built-in data, file formats, validation."""

import json
import math

import pytest

from suture_planner.core.catalog import load_catalog, nearest_needles, select_needles
from suture_planner.core.errors import CatalogError

ROWS = [{"name": "A", "shape": "1/2", "arc_length_mm": 30, "manufacturer": "M"},
        {"name": "B", "shape": 0.375, "arc_length_mm": "19"}]


STANDARD_SHAPES = {"1/4": 0.25, "3/8": 0.375, "1/2": 0.5, "5/8": 0.625}


def test_builtin_catalog_has_sourced_ctx():
    needles = load_catalog()
    ctx = select_needles(needles, ["ctx"])[0]
    assert ctx.manufacturer == "Ethicon"
    assert ctx.shape == 0.5 and ctx.arc_length_mm == 48.0
    assert ctx.diameter_mm == pytest.approx(30.56, abs=0.01)
    assert ctx.arc_angle == pytest.approx(math.pi)


def _mm_variants(value: float) -> set[str]:
    number = f"{value:g}"
    return {f"{number} mm", f"{number}mm", f"{value:.1f} mm", f"{value:.1f}mm"}


@pytest.mark.parametrize("needle", load_catalog(), ids=lambda n: n.name)
def test_builtin_needle_is_a_sourced_commercial_needle(needle):
    """Every built-in entry names its maker and code, and its cited source states the shape
    and arc length recorded here (no unbranded or unsourced entries)."""
    assert needle.manufacturer and "unspecified" not in needle.manufacturer.casefold()
    assert needle.code and needle.name == f"{needle.manufacturer} {needle.code}"
    assert needle.point_type and needle.body_type
    shape = next(text for text, value in STANDARD_SHAPES.items() if value == needle.shape)
    source = needle.source
    assert "http" in source or "arXiv" in source, "source must be a URL or a citable document"
    assert shape in source, f"source of {needle.name} does not state its shape {shape}"
    assert any(v in source for v in _mm_variants(needle.arc_length_mm)), \
        f"source of {needle.name} does not state its arc length {needle.arc_length_mm} mm"


def test_builtin_catalogue_is_consistent():
    needles = load_catalog()
    assert all(n.shape in STANDARD_SHAPES.values() for n in needles)
    keys = [(n.manufacturer.casefold(), n.code.casefold()) for n in needles]
    assert len(keys) == len(set(keys)), "a needle code is listed twice for one manufacturer"
    assert len({n.manufacturer for n in needles}) >= 2


def test_list_of_dicts_and_specs():
    needles = load_catalog(ROWS)
    assert [n.name for n in needles] == ["A", "B"]
    assert needles[1].arc_length_mm == 19.0 and needles[0].shape == 0.5
    assert load_catalog(list(needles)) == needles


@pytest.mark.parametrize("suffix", [".csv", ".json", ".yaml"])
def test_file_formats(tmp_path, suffix):
    path = tmp_path / f"needles{suffix}"
    if suffix == ".csv":
        path.write_text("name,shape,arc_length_mm\nA,1/2,30\nB,0.375,19\n")
    elif suffix == ".json":
        path.write_text(json.dumps(ROWS))
    else:
        path.write_text("needles:\n  - {name: A, shape: 1/2, arc_length_mm: 30}\n"
                        "  - {name: B, shape: 0.375, arc_length_mm: 19}\n")
    needles = load_catalog(path)
    assert [(n.name, n.shape, n.arc_length_mm) for n in needles] == [("A", 0.5, 30.0),
                                                                     ("B", 0.375, 19.0)]


@pytest.mark.parametrize(("content", "suffix", "field"), [
    ("name,shape,arc_length_mm\n", ".csv", "catalog"),
    ("[]", ".json", "catalog"),
    ("{not json", ".json", "catalog"),
    ('[{"name": "A", "shape": "half", "arc_length_mm": 3}]', ".json", "shape"),
    ('[{"name": "A", "shape": 1.5, "arc_length_mm": 3}]', ".json", "shape"),
    ('[{"name": "A", "shape": 0.5, "arc_length_mm": -3}]', ".json", "arc_length_mm"),
    ('[{"name": "A", "shape": 0.5}]', ".json", "arc_length_mm"),
    ('[{"name": "A", "shape": 0.5, "arc_length_mm": 3}, {"name": "a", "shape": 0.5, '
     '"arc_length_mm": 4}]', ".json", "catalog"),
    ("x: [1, 2", ".yaml", "catalog"),
    ("a,b", ".txt", "catalog"),
])
def test_malformed_catalogues(tmp_path, content, suffix, field):
    path = tmp_path / f"bad{suffix}"
    path.write_text(content)
    with pytest.raises(CatalogError) as info:
        load_catalog(path)
    assert info.value.field.endswith(field)


def test_missing_file():
    with pytest.raises(CatalogError, match="not found"):
        load_catalog("/nonexistent/needles.csv")


def test_nearest_needles_same_shape_closest_first():
    needles = load_catalog([*ROWS, {"name": "C", "shape": 0.5, "arc_length_mm": 45}])
    near = nearest_needles(needles, 0.5, 28.0)
    assert [n.name for n in near] == ["C", "A"]
