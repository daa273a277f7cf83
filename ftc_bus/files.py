"""Reading the JSON files the stack hands between its parts (bus configs, operating points)."""

from __future__ import annotations

import json
import os
from pathlib import Path


def read_json_object(path: str | os.PathLike, error: type[Exception], what: str) -> dict:
    """The JSON object in the file; `error` names `what` and the problem (unreadable, not JSON,
    not an object)."""
    try:
        raw = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise error(f"cannot read {what} {path}: {exc}") from exc
    if not isinstance(raw, dict):
        raise error(f"{what} {path} must be a JSON object")
    return raw
