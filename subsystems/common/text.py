"""The one reading of quakerail's plain-text data files (ground-motion records, measured track
irregularities): how the bytes become lines and a line becomes fields, so that every text reader
accepts and refuses the same things.

- Encoding: UTF-8, with or without a byte-order mark (editors on Windows write one). Bytes that
  are not UTF-8 are replaced (U+FFFD), so that they fail as "not a number" on their own line,
  named by the reader, and are harmless in comments and free-text header lines. A UTF-16 file
  (its byte-order mark) is refused as such: decoded as UTF-8 every line would be garbage.
- Fields: separated by white space, or by one comma with optional white space around it. Two
  commas with nothing between them, or a comma at either end of the line, leave an empty field:
  refused, since a missing number is not a separator.
"""
from __future__ import annotations

import re
from pathlib import Path

_UTF8_BOM = b"\xef\xbb\xbf"
_UTF16_BOMS = (b"\xff\xfe", b"\xfe\xff")
_SEPARATOR = re.compile(r"\s*,\s*|\s+")


class TextError(ValueError):
    """A text file or line cannot be read as quakerail data; the reader adds the file and line."""


def decode(raw: bytes) -> str:
    """The text of a data file's bytes (see the module docstring)."""
    if raw.startswith(_UTF8_BOM):
        raw = raw[len(_UTF8_BOM):]
    elif raw.startswith(_UTF16_BOMS):
        raise TextError("UTF-16 text (it starts with a UTF-16 byte-order mark); save it as UTF-8 or ASCII")
    return raw.decode("utf-8", errors="replace")


def read_text(path: Path | str) -> str:
    """The decoded text of a file (OSError as raised by reading it; TextError for UTF-16)."""
    return decode(Path(path).read_bytes())


def split_fields(line: str) -> list[str]:
    """The fields of one data line (see the module docstring); TextError for an empty field."""
    fields = _SEPARATOR.split(line.strip())
    if fields == [""]:
        return []
    if "" in fields:
        raise TextError("empty field: fields are separated by blanks or one comma, and a comma stands only "
                        "between two values")
    return fields
