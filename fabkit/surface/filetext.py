"""Text of model files: decoding (UTF-8, a leading byte-order mark dropped, binary refused),
the integer token, one-line excerpts of a parser's error."""

from __future__ import annotations

import re

from fabkit.errors import InputError

INTEGER = re.compile(r"[+-]?[0-9]+")
"""A whole number as a voxel list or OBJ face writes it (converted by fabkit.parse.parse_int)."""


def decode_text(data: bytes, label: str, what: str) -> str:
    if b"\x00" in data:
        raise InputError(f"{label}: looks binary (NUL bytes), not {what}; check the file "
                         "and its extension")
    try:
        # A byte-order mark at the start is no content (editors on Windows write one).
        return data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        raise InputError(f"{label}: is not UTF-8 text (byte {exc.start}), not {what}; "
                         "check the file and its extension") from None


def one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text[:120]

