"""Checks of an ``.npz`` file *before* any array in it is decompressed or allocated.

An ``.npz`` is a zip archive of ``.npy`` members. :func:`inspect_npz` reads only the zip
directory and each member's ``.npy`` header (a few hundred bytes): names, compression, the
declared dtype and shape and the member's declared size. :func:`check_members` compares them
with what the caller expects, so a hostile file (an extra 3 GiB member, a header that claims a
huge shape, an object array) is refused before it can take memory.
"""

from __future__ import annotations

import math
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["MemberHeader", "check_members", "inspect_npz"]

_COMPRESSIONS = (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)


@dataclass(frozen=True)
class MemberHeader:
    """What one ``.npy`` member of an archive declares about itself."""

    name: str
    """The array name (the member name without ``.npy``)."""
    dtype: np.dtype[Any]
    shape: tuple[int, ...]
    file_size: int
    """Uncompressed size the zip directory declares, bytes."""
    data_size: int
    """Bytes the header's dtype and shape need (the member must hold header + exactly these)."""
    header_size: int


def _read_header(zf: zipfile.ZipFile, info: zipfile.ZipInfo, where: str) -> MemberHeader:
    name = info.filename.removesuffix(".npy")
    with zf.open(info) as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(f, max_header_size=10_000)
        elif version in ((2, 0), (3, 0)):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(f, max_header_size=10_000)
        else:
            raise ValueError(f"{where}: member {info.filename!r} has .npy version {version}")
        header_size = f.tell()
    if dtype.hasobject:
        raise ValueError(f"{where}: array {name!r} holds Python objects (dtype {dtype}): refused")
    if fortran:
        raise ValueError(f"{where}: array {name!r} is in Fortran order; expected C order")
    if any(not isinstance(n, int) or n < 0 for n in shape):
        raise ValueError(f"{where}: array {name!r} declares an invalid shape {shape}")
    data_size = math.prod(shape) * dtype.itemsize
    return MemberHeader(name, dtype, tuple(shape), info.file_size, data_size, header_size)


def inspect_npz(
    path: str | Path, *, max_members: int = 64, stored_only: bool = False
) -> dict[str, MemberHeader]:
    """The members of an ``.npz`` by array name, from the zip directory and the ``.npy``
    headers only. ``ValueError`` for anything that is not a plain npz: a non-zip file, too many
    members, other names, encrypted or unusually compressed members, a member whose declared
    size differs from what its header declares. ``stored_only`` (files written by
    ``numpy.savez``): no compression at all, so what the arrays take in memory is what they take
    on disk (no zip bomb)."""
    where = repr(str(path))
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            if len(infos) > max_members:
                raise ValueError(f"{where}: {len(infos)} members, at most {max_members} expected")
            out: dict[str, MemberHeader] = {}
            for info in infos:
                if not info.filename.endswith(".npy") or "/" in info.filename:
                    raise ValueError(f"{where}: unexpected member {info.filename!r}")
                allowed = (zipfile.ZIP_STORED,) if stored_only else _COMPRESSIONS
                stored_mismatch = (
                    info.compress_type == zipfile.ZIP_STORED
                    and info.compress_size != info.file_size
                )
                if info.flag_bits & 0x1 or info.compress_type not in allowed or stored_mismatch:
                    raise ValueError(
                        f"{where}: member {info.filename!r} is encrypted or compressed with "
                        f"method {info.compress_type}"
                    )
                header = _read_header(zf, info, where)
                if header.name in out:
                    raise ValueError(f"{where}: member {info.filename!r} appears twice")
                if header.file_size != header.header_size + header.data_size:
                    raise ValueError(
                        f"{where}: member {info.filename!r} declares {header.file_size} bytes, "
                        f"its header {header.header_size + header.data_size}"
                    )
                out[header.name] = header
            return out
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError) as err:
        raise ValueError(
            f"{where} is not a readable npz file (truncated or foreign?): {err}"
        ) from err


def check_members(
    headers: Mapping[str, MemberHeader],
    expected: Mapping[str, tuple[np.dtype[Any], tuple[int, ...]]],
    where: str,
    *,
    max_bytes: int,
) -> None:
    """Every expected array present with its dtype and shape, no other member, and the total
    declared size within ``max_bytes``."""
    extra = sorted(set(headers) - set(expected))
    if extra:
        raise ValueError(f"{where}: unexpected arrays {extra}")
    for name, (dtype, shape) in expected.items():
        if name not in headers:
            raise ValueError(f"{where}: array {name!r} is missing")
        h = headers[name]
        if h.shape != tuple(shape) or h.dtype != dtype:
            raise ValueError(
                f"{where}: array {name!r} has shape {h.shape} and dtype {h.dtype}, "
                f"expected {tuple(shape)} and {np.dtype(dtype)}"
            )
    total = sum(h.file_size for h in headers.values())
    if total > max_bytes:
        raise ValueError(
            f"{where}: the arrays take {total} bytes uncompressed, over the cap of {max_bytes}"
        )
