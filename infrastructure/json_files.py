"""Reading and writing JSON files, with failures raised as the caller's error type naming the file."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


def read_json(path: str | Path, what: str, error: type[Exception]) -> Any:
    """The JSON document in `path`; an unreadable or malformed file raises `error` naming `what`
    and the file."""
    try:
        return json.loads(Path(path).read_text())
    except OSError as problem:
        raise error(f"cannot read {what} {path}: {problem.strerror}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as problem:
        raise error(f"{what} {path} is not JSON: {problem}") from None


def write_json(path: str | Path, document: Any, what: str, error: type[Exception], **dumps: Any) -> Path:
    """Write `document` (formatted by json.dumps(document, **dumps), plus a final newline) to `path`,
    whole or not at all: through a temporary sibling that replaces the file. Missing parent folders
    are made; a path that cannot be written raises `error` naming `what` and the file."""
    path = Path(path)
    text = json.dumps(document, **dumps) + "\n"
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary.write_text(text)
        temporary.replace(path)
    except OSError as problem:
        temporary.unlink(missing_ok=True)
        raise error(f"cannot write {what} {path}: {problem.strerror or problem}") from None
    except BaseException:  # a stop (Ctrl-C, SIGTERM) mid-write leaves no temporary behind either
        temporary.unlink(missing_ok=True)
        raise
    return path
