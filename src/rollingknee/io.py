"""Atomic file writes: a crash or Ctrl-C never leaves a half-written result."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from .errors import GaitFileError

__all__ = ["atomic_write_bytes", "atomic_write_json", "atomic_write_text", "read_json"]


def atomic_write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to a temporary file beside ``path``, fsync it, then rename over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # mkstemp makes the file private (0600); results are ordinary files (0666 & ~umask)
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: Path, text: str) -> Path:
    """Atomically write UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: Path, doc: Any) -> Path:
    """Atomically write ``doc`` as compact strict JSON (NaN refused), one line."""
    text = json.dumps(doc, allow_nan=False, separators=(",", ":"))
    return atomic_write_text(Path(path), text + "\n")


def read_json(path: str | os.PathLike, what: str) -> Any:
    """The parsed JSON document at ``path``; a missing, unreadable or corrupt file raises a
    one-line :class:`~rollingknee.errors.GaitFileError` naming ``what`` ("gait file", ...)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise GaitFileError(f"{p}: no such {what}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise GaitFileError(f"{p}: unreadable ({exc.__class__.__name__})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise GaitFileError(
            f"{p}: not valid JSON (truncated or corrupt?): {exc.msg} at line {exc.lineno}"
        ) from None
