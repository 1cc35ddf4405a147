"""``suture-catalog check``: row-by-row account, exit codes, one-line errors."""

import subprocess
import sys

import pytest

from suture_planner.apps.catalog_cli import run


def test_check_prints_each_row_as_understood(tmp_path, capsys):
    stock = tmp_path / "stock.csv"
    stock.write_text("name,shape,arc_length_mm,code,colour\nOwn,half,30,,blue\n"
                     "Braun,,,HR 26,\nTwin,0.5,30,,\n")
    assert run(["check", str(stock)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].startswith("row 1: Own")
    assert "1/2 circle, arc 30 mm" in out and "as stated" in out
    assert "decoded from code 'HR 26'" in out and "arc 26 mm" in out
    assert "same geometry as row 1" in out
    assert "3 needles, 2 geometries to plan, 1 decoded" in out
    assert "ignored columns (not read): colour" in out


def test_check_of_the_builtin_catalogue(capsys):
    assert run(["check"]) == 0
    out = capsys.readouterr().out
    assert "built-in catalogue: 18 needles, 15 geometries to plan, 3 decoded" in out
    assert out.count("source: ") == 18


@pytest.mark.parametrize(("content", "status", "expected"), [
    (None, 1, "file not found"),
    ("name,shape,arc_length_mm\nA,1/2,30\nB,7/5,19\n", 2, "row 2 (line 3), name 'B', column "
                                                         "shape"),
    ("name,shape,arc_length_mm\n", 2, "contains no needles"),
])
def test_bad_file_exits_with_one_line_and_no_traceback(tmp_path, content, status, expected):
    stock = tmp_path / "stock.csv"
    if content is not None:
        stock.write_text(content)
    proc = subprocess.run([sys.executable, "-m", "suture_planner.apps.catalog_cli", "check",
                           str(stock)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == status
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert expected in proc.stderr and proc.stdout == ""
