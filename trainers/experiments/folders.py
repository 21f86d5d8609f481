"""The folders the commands write into and the ``run.json`` they read back, checked before use.

An output path comes from the command line and a ``run.json`` from a folder anyone may have edited, so
both are checked the way a config is: a path that is a file where a folder belongs, or a ``run.json``
that is not a small JSON object of the expected fields, is one ``ValueError`` naming it, before any run
starts or any figure is drawn.
"""

from __future__ import annotations

import csv
import fcntl
import io
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

#: Largest ``run.json`` read back (the runner writes about 1 KB; a config's strategies make it longer).
MAX_RUN_JSON_BYTES = 1 << 20


def output_folder(path: str | Path, option: str = "--out") -> Path:
    """``path`` as a folder to write into, created with its parents; a ``ValueError`` naming ``option``
    when it, or the nearest part of it that exists, is not a folder."""
    path = Path(path)
    existing = next((part for part in (path, *path.parents) if part.exists()), None)
    if existing is not None and not existing.is_dir():
        where = f"{path} is" if existing == path else f"{path}: {existing} is"
        raise ValueError(f"{option}: {where} a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ValueError(f"{option}: cannot create the folder {path} ({err.strerror})") from None
    return path


def output_file(path: str | Path, option: str = "--out") -> Path:
    """``path`` as a file to write: its folder is created (as :func:`output_folder`); a ``ValueError``
    when ``path`` is itself a folder."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{option}: {path} is a folder, not a file")
    output_folder(path.parent, option)
    return path


def read_run_json(path: Path) -> dict[str, Any]:
    """A folder's ``run.json``: a JSON object of at most :data:`MAX_RUN_JSON_BYTES`, whose ``threshold``
    and ``optimum`` are numbers (or absent) and whose ``references`` map names to numbers."""
    size = path.stat().st_size
    if size > MAX_RUN_JSON_BYTES:
        raise ValueError(f"{path}: {size:,} bytes; a run.json holds at most {MAX_RUN_JSON_BYTES:,}")
    try:
        meta = json.loads(path.read_bytes().decode("utf-8"))
    except RecursionError:
        raise ValueError(f"{path}: nested too deeply to be a run.json") from None
    except ValueError as err:  # not UTF-8, not JSON, or an integer of thousands of digits
        raise ValueError(f"{path}: not JSON ({' '.join(str(err).split())[:200]})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: must hold a JSON object, got {type(meta).__name__}")
    for key in ("threshold", "optimum"):
        _number_or_none(meta.get(key), f"{path}: {key}")
    references = meta.get("references") or {}
    if not isinstance(references, dict):
        raise ValueError(f"{path}: references must be an object of name -> reward")
    for name, value in references.items():
        if _number_or_none(value, f"{path}: references.{name}") is None:
            raise ValueError(f"{path}: references.{name} must be a number, got null")
    return meta


def write_run_json(path: Path, record: dict[str, Any]) -> None:
    """Write a folder's ``run.json`` (``compare``'s and ``train``'s alike), the file
    :func:`read_run_json` reads back."""
    path.write_text(json.dumps(record, indent=1), encoding="utf-8")


def _number_or_none(value: Any, where: str) -> float | None:
    if value is None:
        return None
    number = math.nan
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        number = float(value) if isinstance(value, float) or value.bit_length() <= 1000 else math.inf
    if not math.isfinite(number):
        raise ValueError(f"{where} must be a finite number, got {str(value)[:40]!r}")
    return number


def csv_text(rows: Sequence[Sequence[Any]], header: Sequence[str] | None = None) -> str:
    """``rows`` (``header`` first) as CSV text: the one serialisation of every CSV file a command writes."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    if header is not None:
        writer.writerow(header)
    writer.writerows(rows)
    return buffer.getvalue()


def append_rows(path: Path, rows: Sequence[Sequence[Any]], header: Sequence[str] | None = None) -> None:
    """Append ``rows`` in one ``write`` under an exclusive lock, header first if the file is new: two
    processes appending to one file never interleave their rows."""
    with path.open("a", newline="", encoding="utf-8") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            handle.write(csv_text(rows, header if handle.tell() == 0 else None))
            handle.flush()
            os.fsync(handle.fileno())
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
