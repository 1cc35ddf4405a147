"""Reading a user's YAML or JSON file (a config, a wound, an error model) with errors that name
the setting it was given for: one reader, so every such file fails the same clear way."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from suture_planner.core.errors import InvalidInputError


def read_data_file(path: str | Path, field: str) -> Any:
    """The content of a JSON (``.json``) or YAML (any other suffix) file.

    A missing file is an InvalidInputError on ``field`` saying "file not found" (the command
    lines exit 1 on it); a file that does not parse is one saying "cannot parse".
    """
    file = Path(path)
    if not file.is_file():
        raise InvalidInputError(field, f"file not found: {path}")
    text = file.read_text(encoding="utf-8")
    try:
        if file.suffix.lower() == ".json":
            return json.loads(text)
        import yaml  # only needed for YAML files

        return yaml.safe_load(text)
    except Exception as exc:  # json.JSONDecodeError, yaml.YAMLError: no common base
        raise InvalidInputError(field, f"cannot parse {path}: {exc}") from None
