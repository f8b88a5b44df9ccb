"""The text of a data file in the encoding it carries: a byte-order mark (UTF-8, UTF-16,
UTF-32), an XML declaration's ``encoding``, else UTF-8; binary files refused by name."""

from __future__ import annotations

import codecs
import re
from pathlib import Path

from descent_env.errors import RoadDataError

_BOMS = (
    (codecs.BOM_UTF32_LE, "utf-32-le"),
    (codecs.BOM_UTF32_BE, "utf-32-be"),
    (codecs.BOM_UTF8, "utf-8"),
    (codecs.BOM_UTF16_LE, "utf-16-le"),
    (codecs.BOM_UTF16_BE, "utf-16-be"),
)
_DECLARED = re.compile(rb"""^\s*<\?xml[^>]*?encoding\s*=\s*["']([A-Za-z0-9._-]+)["']""")
_DECLARATION = re.compile(r"""^\s*<\?xml[^>]*\?>""")


def read_text(path: str | Path, xml: bool = False) -> str:
    """The file's text. With ``xml``, its XML declaration is removed: the text is already
    decoded, and parsers refuse a str that still declares an encoding."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except IsADirectoryError:
        raise RoadDataError(str(path), "file", "is a folder, not a file") from None
    except OSError as e:
        raise RoadDataError(str(path), "file", f"cannot be read ({e.strerror})") from None
    encoding, start = "utf-8", 0
    for bom, name in _BOMS:
        if data.startswith(bom):
            encoding, start = name, len(bom)
            break
    else:
        if b"\x00" in data[:4096]:
            raise RoadDataError(str(path), "file", "is binary, not a text file (GPX, KML or CSV)")
        declared = _DECLARED.match(data[:200]) if xml else None
        if declared:
            encoding = declared.group(1).decode("ascii")
    try:
        text = data[start:].decode(encoding)
    except LookupError:
        raise RoadDataError(str(path), "encoding", f"unknown encoding {encoding!r} declared") from None
    except UnicodeDecodeError as e:
        raise RoadDataError(
            str(path),
            "encoding",
            f"not valid {encoding} at byte {start + e.start} (declare the file's encoding)",
        ) from None
    return _DECLARATION.sub("", text, count=1) if xml else text
