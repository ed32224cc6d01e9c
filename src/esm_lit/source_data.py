"""The error of every reader of source data (images, pose and record files, frame lists, SDF worlds), and the
text-file reader they share.

It sits below sim/ and realdata/ so both raise the same class; ``esm_lit.realdata.SourceDataError`` is the same
object.
"""
from __future__ import annotations

import os
from pathlib import Path


class SourceDataError(ValueError):
    """Bad or missing source data (images, pose files, frame lists, SDF); the message names the file."""


def read_text_file(path: str | os.PathLike, what: str) -> str:
    """The UTF-8 text of a small text file (a sequence or record file: ``what`` names it in errors);
    SourceDataError naming the file when it is binary (not UTF-8, or holding NUL bytes)."""
    path = Path(path)
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SourceDataError(f"{path}: binary, not a text {what} (byte {e.start} is not UTF-8)") from None
    if "\x00" in text:
        raise SourceDataError(f"{path}: binary, not a text {what} (NUL byte at offset {text.index(chr(0))})")
    return text
