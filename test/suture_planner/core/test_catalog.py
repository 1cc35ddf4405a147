"""Catalogue: built-in data, file formats, validation."""

import json
import math
from pathlib import Path

import pytest

from suture_planner.core.catalog import (
    load_catalog,
    nearest_needles,
    parse_shape,
    read_catalog_records,
    select_needles,
    unknown_columns,
)
from suture_planner.core.errors import CatalogError
from suture_planner.core.needle_codes import UndecodableCodeError, decode_needle_code
from suture_planner.core.optimizer import plan
from suture_planner.core.paper import PAPER_TISSUE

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
    assert not ctx.decoded


@pytest.mark.parametrize("needle", load_catalog(), ids=lambda n: n.name)
def test_every_builtin_row_has_a_source_and_an_ordering_code(needle):
    assert needle.manufacturer and needle.code
    assert needle.source.startswith("https://") or "arXiv" in needle.source
    assert needle.shape in STANDARD_SHAPES.values()


@pytest.mark.parametrize("needle", [n for n in load_catalog() if n.decoded],
                         ids=lambda n: n.name)
def test_decoded_builtin_rows_follow_the_legend(needle):
    """Decoded rows hold exactly what the DIN letter legend gives for their code."""
    decoded = decode_needle_code(needle.code)
    assert (needle.shape, needle.arc_length_mm) == (decoded.shape, decoded.arc_length_mm)


def test_builtin_catalogue_rows():
    needles = load_catalog()
    assert len(needles) == 18
    assert {n.code for n in needles if n.decoded} == {"HR 22", "HR 26", "HR 37S"}
    by_code = {n.code: n for n in needles}
    assert (by_code["HR 37S"].shape, by_code["HR 37S"].arc_length_mm) == (0.5, 37.0)
    # The stated Eickemeyer rows agree with the legend: the number is the length in mm.
    for code in ("HR 17", "DSP 6"):
        stated, decoded = by_code[code], decode_needle_code(code)
        assert (stated.shape, stated.arc_length_mm) == (decoded.shape, decoded.arc_length_mm)
        assert not stated.decoded
    assert by_code["MSNSABSB40R1"].note and by_code["CE-12"].note
    keys = [(n.manufacturer.casefold(), n.code.casefold()) for n in needles]
    assert len(keys) == len(set(keys)), "a needle code is listed twice for one manufacturer"


def test_same_geometry_rows_stay_separate_and_are_planned_once():
    by_code = {n.code: n for n in load_catalog()}
    assert by_code["MSNSABSB30R1"].geometry == by_code["MSNSABSB40R1"].geometry
    ctx, twin, other = by_code["CTX"], by_code["MSNSABSB2R4"], by_code["C-13"]
    assert ctx.geometry == twin.geometry and ctx != twin
    plan(PAPER_TISSUE, catalog=[other])  # the normalisation is cached from here on
    single = plan(PAPER_TISSUE, catalog=[ctx, other])
    both = plan(PAPER_TISSUE, catalog=[ctx, twin, other])
    assert both.stats.grid_candidates == single.stats.grid_candidates
    # The same search; the twin's row of the ranking costs one model evaluation to report.
    assert both.stats.candidates_evaluated - single.stats.candidates_evaluated <= 1
    assert both.needle == ctx  # ties go to the first row
    twin_rank = next(a for a in both.alternatives if a.needle == twin)
    assert twin_rank.cost == both.cost


@pytest.mark.parametrize(("text", "shape"), [
    ("1/2", 0.5), ("0.5", 0.5), ("half", 0.5), ("Half", 0.5), ("1/2 circle", 0.5),
    (" 3/8 ", 0.375), ("three-eighths", 0.375), ("quarter", 0.25), ("5/8", 0.625), (0.5, 0.5),
])
def test_shape_spellings(text, shape):
    assert parse_shape(text, "row 1") == shape


@pytest.mark.parametrize(("code", "shape", "length"), [
    ("HR 26", 0.5, 26.0), ("DS 19", 0.375, 19.0), ("HR 37S", 0.5, 37.0), ("VR 12", 0.25, 12.0),
    ("FS-30", 0.625, 30.0), ("dsp6", 0.375, 6.0), ("HR 17", 0.5, 17.0),
])
def test_din_codes_decode(code, shape, length):
    decoded = decode_needle_code(code)
    assert (decoded.shape, decoded.arc_length_mm) == (shape, length)


@pytest.mark.parametrize(("code", "reason"), [
    ("GS 60", "straight"), ("KS 40", "ski"), ("C-17", "curvature letter"),
    ("MSNSABSB20R2", "not a DIN-style"), ("CTX", "not a DIN-style"), ("", "not a DIN-style"),
])
def test_codes_that_do_not_decode(code, reason):
    with pytest.raises(UndecodableCodeError, match=reason):
        decode_needle_code(code)


def test_user_stock_rows_decode_and_say_so(tmp_path):
    path = tmp_path / "stock.csv"
    path.write_text("name,shape,arc_length_mm,code\nOwn,half,30,\nBraun,,,HR 26\n"
                    "Partly,1/2,,HR 22\n")
    own, braun, partly = load_catalog(path)
    assert (own.shape, own.decoded) == (0.5, False)
    assert (braun.shape, braun.arc_length_mm, braun.decoded) == (0.5, 26.0, True)
    assert (partly.arc_length_mm, partly.decoded) == (22.0, True)


@pytest.mark.parametrize(("body", "row", "column"), [
    ("A,1/2,30,\nB,3/8,19,\nC,1/3x,20,\n", "row 3 (line 4)", "shape"),
    ("A,1/2,30,\nB,3/8,-19,\n", "row 2 (line 3)", "arc_length_mm"),
    ("A,1/2,30,\nB,,,C-17\n", "row 2 (line 3)", "shape"),
    ("A,1/2,30,\nB,,19,\n", "row 2 (line 3)", "shape"),
    ("A,1/2,30,\nB,3/8,,HR 19\n", "row 2 (line 3)", "shape"),  # contradicts the code
    ("A,1/2,30,\n,3/8,19,\n", "row 2 (line 3)", "name"),
    ("A,1/2,30,\na,3/8,19,\n", "row 2 (line 3)", "name"),  # same name as row 1
    ("A,1/2,30,\nB,3/8,19,,extra\n", "row 2 (line 3)", "more values"),
])
def test_user_stock_with_a_bad_row_is_refused_naming_row_and_column(tmp_path, body, row,
                                                                     column):
    path = tmp_path / "stock.csv"
    path.write_text("name,shape,arc_length_mm,code\n" + body)
    with pytest.raises(CatalogError) as info:
        load_catalog(path)
    message = str(info.value)
    assert f"stock.csv {row}" in message
    assert column in message
    assert "\n" not in message


def test_yaml_rows_are_numbered(tmp_path):
    path = tmp_path / "stock.yaml"
    path.write_text("- {name: A, shape: half, arc_length_mm: 30}\n"
                    "- {name: B, shape: 2, arc_length_mm: 30}\n")
    with pytest.raises(CatalogError, match=r"stock.yaml row 2, name 'B', column shape"):
        load_catalog(path)


def test_template_stock_file_loads():
    template = Path(__file__).parents[3] / "config" / "needle_stock_template.csv"
    needles = load_catalog(template)
    assert any(n.decoded for n in needles) and any(not n.decoded for n in needles)
    assert unknown_columns(read_catalog_records(template)) == []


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
    ('[{"name": "A", "shape": "halfish", "arc_length_mm": 3}]', ".json", "shape"),
    ('[{"name": "A", "shape": 1.5, "arc_length_mm": 3}]', ".json", "shape"),
    ('[{"name": "A", "shape": 0.5, "arc_length_mm": -3}]', ".json", "arc_length_mm"),
    ('[{"name": "A", "shape": 0.5}]', ".json", "arc_length_mm"),
    ('[{"name": "A", "shape": 0.5, "arc_length_mm": 3}, {"name": "a", "shape": 0.5, '
     '"arc_length_mm": 4}]', ".json", "name"),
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
