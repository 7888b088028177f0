"""File helpers shared by the readers: transparent gzip, text decoding, clip names.
(Writers use :mod:`dronecine.files`.)"""

from __future__ import annotations

import gzip
from pathlib import Path

from dronecine.errors import InputError

GZIP_MAGIC = b"\x1f\x8b"


def clip_name(path: str | Path) -> str:
    """The clip's label: the file name without ``.gz`` and its format extension
    (``05_02.amc.gz`` -> ``05_02``). Tables, and the per-clip disturbance seed, use it."""
    name = Path(path).name
    if name.lower().endswith(".gz"):
        name = name[:-3]
    return Path(name).stem


def check_readable(path: str | Path) -> Path:
    p = Path(path)
    if not p.exists():
        raise InputError(p, "no such file")
    if p.is_dir():
        raise InputError(p, "is a directory, expected a file")
    return p


def read_bytes(path: str | Path) -> bytes:
    """The file's bytes, gunzipped when the file is gzip-compressed (by content, not name)."""
    p = check_readable(path)
    data = p.read_bytes()
    if data[:2] == GZIP_MAGIC:
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError) as exc:
            raise InputError(p, f"corrupt gzip data ({exc})") from None
    return data


def open_text(path: str | Path) -> str:
    """The file as text (UTF-8, or Latin-1 for old exports); an empty file is an error."""
    data = read_bytes(path)
    if not data.strip():
        raise InputError(path, "file is empty")
    if b"\x00" in data[:4096]:
        raise InputError(path, "binary data where a text file was expected")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")
