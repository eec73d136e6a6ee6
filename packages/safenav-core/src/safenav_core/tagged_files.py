"""The checks every SafeNav file pair ``stem.json`` + ``stem.safetensors`` passes before its
tensors are read (safe-sac's checkpoints, Lyapunov-RRT's ROA tables): both files exist, the JSON
is valid and bounded (:mod:`safenav_core.safe_json`), carries the expected format tag and
version, and records the SHA-256 of the tensor file. ``ValueError`` names the file and field.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from safenav_core import safe_json

__all__ = ["check_recorded_sha256", "file_sha256", "read_tagged_json"]


def file_sha256(path: Path) -> str:
    """The hex SHA-256 of the file's bytes (read in 1 MiB chunks)."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_tagged_json(
    stem: str | Path, *, what: str, fmt: str, version: int
) -> tuple[dict[str, Any], Path, Path]:
    """(the JSON object, its path, the tensor file's path) of the pair at ``stem``, once both
    files exist and the JSON is a ``what`` (field ``format`` is ``fmt``) of ``version``."""
    stem = Path(stem)
    json_path = stem.with_name(stem.name + ".json")
    tensor_path = stem.with_name(stem.name + ".safetensors")
    for p in (json_path, tensor_path):
        if not p.is_file():
            raise ValueError(f"{what} file {str(p)!r} does not exist")
    doc = safe_json.load(json_path)
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        raise ValueError(f"{str(json_path)!r} is not a {what} (format tag 'format' is not {fmt!r})")
    if doc.get("version") != version:
        raise ValueError(
            f"{str(json_path)!r}: unsupported {what} version {doc.get('version')!r} "
            f"(field 'version', expected {version})"
        )
    return doc, json_path, tensor_path


def check_recorded_sha256(
    doc: dict[str, Any], json_path: Path, tensor_path: Path, *, what: str
) -> None:
    """``ValueError`` unless the tensor file's SHA-256 is the one the JSON's field ``sha256``
    records."""
    if file_sha256(tensor_path) != doc.get("sha256"):
        raise ValueError(
            f"{str(tensor_path)!r} does not match the SHA-256 (field 'sha256') recorded in "
            f"{json_path.name} (tampered with, truncated, or from another {what})"
        )
