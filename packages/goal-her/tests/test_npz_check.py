"""goal_her.npz_check: an npz is inspected from its zip directory and .npy headers only."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np
import pytest

from goal_her.npz_check import check_members, inspect_npz


def _member(array: np.ndarray, data: bytes | None = None) -> bytes:
    f = io.BytesIO()
    np.lib.format.write_array_header_1_0(f, np.lib.format.header_data_from_array_1_0(array))
    return f.getvalue() + (array.tobytes() if data is None else data)


def _write(path: Path, members: dict[str, bytes], method: int = zipfile.ZIP_STORED) -> Path:
    with zipfile.ZipFile(path, "w", compression=method) as zf:
        for name, payload in members.items():
            zf.writestr(name, payload)
    return path


def test_headers_of_a_numpy_file(tmp_path: Path) -> None:
    path = tmp_path / "a.npz"
    with path.open("wb") as f:
        np.savez(f, x=np.zeros((3, 2), np.float32), y=np.arange(4))
    headers = inspect_npz(path, stored_only=True)
    assert headers["x"].shape == (3, 2) and headers["x"].dtype == np.float32
    assert headers["y"].shape == (4,)
    check_members(headers, {"x": (np.dtype("float32"), (3, 2)), "y": (np.dtype("int64"), (4,))},
                  "a.npz", max_bytes=10_000)  # fmt: skip
    with pytest.raises(ValueError, match="array 'x' has shape"):
        check_members(headers, {"x": (np.dtype("float32"), (3, 3)), "y": (np.dtype("int64"), (4,))},
                      "a.npz", max_bytes=10_000)  # fmt: skip
    with pytest.raises(ValueError, match="over the cap"):
        check_members(headers, {"x": (np.dtype("float32"), (3, 2)), "y": (np.dtype("int64"), (4,))},
                      "a.npz", max_bytes=10)  # fmt: skip
    with pytest.raises(ValueError, match=r"unexpected arrays \['y'\]"):
        check_members(headers, {"x": (np.dtype("float32"), (3, 2))}, "a.npz", max_bytes=10_000)


def test_a_huge_claimed_shape_is_refused_without_reading(tmp_path: Path) -> None:
    fake = np.lib.stride_tricks.as_strided(np.zeros(1, np.float32), (2**40,), (0,))
    path = _write(tmp_path / "a.npz", {"x.npy": _member(fake, b"")})
    with pytest.raises(ValueError, match="declares"):
        inspect_npz(path)


@pytest.mark.parametrize(
    ("members", "method", "message"),
    [
        ({"x.npy": _member(np.zeros(3))}, zipfile.ZIP_DEFLATED, "compressed"),
        ({"x.txt": b"hello"}, zipfile.ZIP_STORED, "unexpected member"),
        ({"d/x.npy": _member(np.zeros(3))}, zipfile.ZIP_STORED, "unexpected member"),
        ({"x.npy": b"\x93NUMPY\x09\x00"}, zipfile.ZIP_STORED, "version|readable|npy"),
        ({"x.npy": _member(np.array([None, 1], dtype=object), b"")}, zipfile.ZIP_STORED, "objects"),
    ],
)
def test_foreign_members_are_refused(
    tmp_path: Path, members: dict, method: int, message: str
) -> None:
    path = _write(tmp_path / "a.npz", members, method)
    with pytest.raises(ValueError, match=message):
        inspect_npz(path, stored_only=True)


def test_not_a_zip(tmp_path: Path) -> None:
    path = tmp_path / "a.npz"
    path.write_bytes(b"not a zip at all")
    with pytest.raises(ValueError, match="not a readable npz file"):
        inspect_npz(path)
