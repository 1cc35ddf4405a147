"""read_data_file: YAML or JSON by suffix, errors naming the setting."""

from __future__ import annotations

import pytest

from suture_planner.core.data_files import read_data_file
from suture_planner.core.errors import InvalidInputError


def test_yaml_and_json_are_read_by_suffix(tmp_path) -> None:
    (tmp_path / "a.yaml").write_text("depth: 5.0\nweights: [1, 2]\n")
    (tmp_path / "a.json").write_text('{"depth": 5.0, "weights": [1, 2]}')
    assert read_data_file(tmp_path / "a.yaml", "config") == {"depth": 5.0, "weights": [1, 2]}
    assert read_data_file(tmp_path / "a.json", "config") == {"depth": 5.0, "weights": [1, 2]}


def test_a_missing_file_and_a_bad_one_name_the_setting(tmp_path) -> None:
    with pytest.raises(InvalidInputError) as missing:
        read_data_file(tmp_path / "none.yaml", "wound")
    assert missing.value.field == "wound" and "file not found" in missing.value.reason
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(InvalidInputError) as bad:
        read_data_file(tmp_path / "bad.json", "error_model")
    assert bad.value.field == "error_model" and "cannot parse" in bad.value.reason
    (tmp_path / "bad.yaml").write_text("a: [1, 2\n")
    with pytest.raises(InvalidInputError, match="cannot parse"):
        read_data_file(tmp_path / "bad.yaml", "config")
