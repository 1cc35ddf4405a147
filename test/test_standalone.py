"""The repository stands alone: no tracked file points at material outside it.

A user of a clone cannot follow a reference to the authors' workspace (a sibling `shared`
folder) or to an absolute path on one machine, so none may appear in code, docs or config.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Written in pieces so that this file does not match itself.
FORBIDDEN = re.compile("|".join([
    r"\.\./" + "shared",
    r"(?<![\w.])" + "shared/(reference|seed|hooks)",
    r"(?<![\w.])/" + r"work/",
    r"(?<![\w.])/" + r"root/",
    r"(?<![\w.])/" + r"home/\w",
]))
TEXT_SUFFIXES = {".py", ".md", ".yaml", ".yml", ".xml", ".urdf", ".txt", ".cfg", ".toml",
                 ".sh", ".csv", ".msg", ".srv", ".action", ".rviz", ".ini", ""}


def _tracked_text_files() -> list[Path]:
    listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                            cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    return [ROOT / name for name in listed
            if Path(name).suffix in TEXT_SUFFIXES and (ROOT / name).is_file()]


def test_no_reference_leaves_the_repository() -> None:
    files = _tracked_text_files()
    assert any(path.name == "README.md" for path in files)  # the walk reads the tree
    offending = []
    for path in files:
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if FORBIDDEN.search(line):
                offending.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not offending, "references outside the repository:\n" + "\n".join(offending)
