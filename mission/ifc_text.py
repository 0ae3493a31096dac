"""Decoding the encoded text of IFC (ISO 10303-21 / STEP) string values.

IFC files are ASCII; other characters are written as escapes (ISO 10303-21, 6.4.3):

- `\\X2\\00FC\\X0\\` ... `\\X0\\`: UTF-16 code units, four hex digits each (surrogate pairs
  for characters outside the BMP), until `\\X0\\`;
- `\\X4\\0001F600\\X0\\`: UCS-4, eight hex digits each;
- `\\X\\FC`: one byte of ISO 8859-1 (two hex digits);
- `\\S\\c`: the character c with its high bit set, in the current ISO 8859 part (`\\PA\\`
  = 8859-1, the default, `\\PB\\` = 8859-2, ... `\\PI\\` = 8859-9);
- `\\\\` is one backslash and, in the file, `''` one apostrophe.

`decode_ifc_text` turns such a value (as read from the file, or as a library hands it over
undecoded) into plain Unicode; malformed escapes are kept as written rather than dropped.
Pure: text in, text out.
"""

from __future__ import annotations

import re
from typing import Final

_PAGES: Final[dict[str, str]] = {
    "A": "iso8859-1",
    "B": "iso8859-2",
    "C": "iso8859-3",
    "D": "iso8859-4",
    "E": "iso8859-5",
    "F": "iso8859-6",
    "G": "iso8859-7",
    "H": "iso8859-8",
    "I": "iso8859-9",
}

_TOKEN = re.compile(
    r"\\X2\\(?P<x2>(?:[0-9A-Fa-f]{4})*)\\X0\\"
    r"|\\X4\\(?P<x4>(?:[0-9A-Fa-f]{8})*)\\X0\\"
    r"|\\X\\(?P<x>[0-9A-Fa-f]{2})"
    r"|\\S\\(?P<s>.)"
    r"|\\P(?P<p>[A-I])\\"
    r"|(?P<bs>\\\\)"
    r"|(?P<q>'')",
    re.DOTALL,
)


def _utf16(hexdigits: str) -> str:
    units = bytes.fromhex(hexdigits)
    return units.decode("utf-16-be", errors="replace")


def _ucs4(hexdigits: str) -> str:
    out = []
    for i in range(0, len(hexdigits), 8):
        cp = int(hexdigits[i : i + 8], 16)
        out.append(chr(cp) if cp <= 0x10FFFF else "\ufffd")
    return "".join(out)


def decode_ifc_text(text: str) -> str:
    """An IFC string value with its escapes decoded ("K\\X2\\00FC\\X0\\che" -> "Küche")."""
    if "\\" not in text and "''" not in text:
        return text
    page = _PAGES["A"]
    out: list[str] = []
    pos = 0
    for m in _TOKEN.finditer(text):
        out.append(text[pos : m.start()])
        pos = m.end()
        if m.group("x2") is not None:
            out.append(_utf16(m.group("x2")))
        elif m.group("x4") is not None:
            out.append(_ucs4(m.group("x4")))
        elif m.group("x") is not None:
            out.append(bytes([int(m.group("x"), 16)]).decode("iso8859-1"))
        elif m.group("s") is not None:
            code = ord(m.group("s"))
            if code < 0x80:
                out.append(bytes([code + 0x80]).decode(page, errors="replace"))
            else:  # not an ASCII character after \S\: keep as written
                out.append(m.group(0))
        elif m.group("p") is not None:
            page = _PAGES[m.group("p")]
        elif m.group("bs") is not None:
            out.append("\\")
        else:
            out.append("'")
    out.append(text[pos:])
    return "".join(out)
