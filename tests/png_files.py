"""Checks on written figures: a real PNG of a sensible size, and no temporary leftovers."""

from __future__ import annotations

import struct
from pathlib import Path

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from the IHDR chunk; raises AssertionError if not a PNG."""
    data = Path(path).read_bytes()
    assert data[:8] == PNG_SIGNATURE, f"{path} is not a PNG"
    assert data[12:16] == b"IHDR", f"{path} has no IHDR chunk first"
    width, height = struct.unpack(">II", data[16:24])
    assert data.rstrip(b"\x00")[-8:-4] == b"IEND", f"{path} is truncated (no IEND)"
    return width, height


def assert_figure(path: Path, *, min_bytes: int = 8_000, max_bytes: int = 600_000) -> None:
    """A complete PNG between 300 and 3000 pixels on each side, of a plausible weight."""
    width, height = png_size(path)
    assert 300 <= width <= 3000 and 250 <= height <= 3000, (path, width, height)
    size = Path(path).stat().st_size
    assert min_bytes <= size <= max_bytes, (path, size)


def leftovers(folder: Path) -> list[Path]:
    """Temporary files of interrupted atomic writes (``.<name>.*``) anywhere in folder."""
    return [p for p in Path(folder).rglob(".*") if p.is_file()]
