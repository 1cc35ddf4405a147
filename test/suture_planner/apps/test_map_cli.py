"""``suture-map``: a PNG with a legend of needle codes, one-line errors with exit codes."""

import subprocess
import sys

import pytest


def run(*args):
    return subprocess.run([sys.executable, "-m", "suture_planner.apps.map_cli", *args],
                          capture_output=True, text=True, timeout=300)


def test_map_png_and_summary(tmp_path):
    png = tmp_path / "map.png"
    proc = run("--angles-deg", "100", "144", "3", "--distances", "10", "38", "3",
               "--wound-width", "5.5", "12", "--out", str(png))
    assert proc.returncode == 0, proc.stderr
    assert png.stat().st_size > 10_000
    assert "3 x 3 map x 2 wound width(s): 18 cells" in proc.stdout
    assert "no wound (w_w >= l_io)" in proc.stdout  # 12 mm wide wound, l_io 10 mm
    assert "CTX (Ethicon CTX)" in proc.stdout


@pytest.mark.parametrize(("args", "status", "text"), [
    (["--catalog", "/no/such/stock.csv"], 1, "file not found"),
    (["--angles-deg", "60", "180", "0"], 2, "angles_deg"),
    (["--distances", "40", "4", "10"], 2, "distances"),
    (["--angles-deg", "60", "200", "3"], 2, "tissue_angles"),
])
def test_bad_input_exits_with_one_line(args, status, text):
    proc = run(*args)
    assert proc.returncode == status
    assert text in proc.stderr and proc.stderr.count("\n") == 1
    assert "Traceback" not in proc.stderr


def test_bad_catalogue_row_exits_2_naming_it(tmp_path):
    stock = tmp_path / "stock.csv"
    stock.write_text("name,shape,arc_length_mm\nA,1/2,30\nB,3/8,zero\n")
    proc = run("--catalog", str(stock), "--angles-deg", "144", "144", "1", "--distances", "16",
               "16", "1", "--out", str(tmp_path / "m.png"))
    assert proc.returncode == 2
    assert "stock.csv row 2 (line 3), name 'B', column arc_length_mm" in proc.stderr
