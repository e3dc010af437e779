"""Text of instrument files: decoding (UTF-8, else Windows-1252, else Latin-1) and line endings
(CR as Asylum writes, LF or CRLF)."""

from __future__ import annotations

from pathlib import Path

from ..errors import DataFormatError

__all__ = ["decode", "read_text", "split_lines"]


def decode(raw: bytes) -> str:
    """``raw`` as text: UTF-16 or UTF-8 when it starts with their byte-order mark (dropped),
    else UTF-8, else Windows-1252, else Latin-1 (which never fails)."""
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            return raw.decode("utf-16")
        except UnicodeDecodeError:
            pass
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    for enc in ("utf-8", "cp1252"):
        try:
            return raw.decode(enc)
        except UnicodeDecodeError:
            continue
    return raw.decode("latin-1")


def split_lines(text: str) -> list[str]:
    """Lines of ``text`` whatever its line endings (CR, LF, CRLF)."""
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


def read_text(path: Path, what: str = "file") -> str:
    """Decoded text of ``path``; an OS error becomes a :class:`DataFormatError` naming the file."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise DataFormatError(f"cannot read {what} ({exc.strerror or exc})", path) from None
    return decode(raw)
