"""IFC (STEP) string escapes decoded."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mission.ifc_text import decode_ifc_text


def _encode_x2(text: str) -> str:
    """Encode every non-ASCII character as an \\X2\\ run (what IFC exporters write)."""
    out = []
    for ch in text:
        if ord(ch) < 128 and ch != "\\":
            out.append(ch)
        elif ch == "\\":
            out.append("\\\\")
        else:
            out.append("\\X2\\" + ch.encode("utf-16-be").hex().upper() + "\\X0\\")
    return "".join(out)


@pytest.mark.parametrize(
    ("raw", "decoded"),
    [
        ("K\\X2\\00FC\\X0\\che", "Küche"),
        ("B\\X2\\00FC\\X0\\ro 2.14", "Büro 2.14"),
        ("Salle \\X2\\00E0\\X0\\ manger", "Salle à manger"),
        ("Ba\\X2\\00F1\\X0\\o", "Baño"),
        ("\\X2\\00C9\\X0\\tage", "Étage"),
        ("Gro\\X2\\00DF\\X0\\raumb\\X2\\00FC\\X0\\ro", "Großraumbüro"),
        ("\\X2\\004B00FC0063\\X0\\he", "Küche"),  # several code units in one run
        ("\\X2\\D83DDE00\\X0\\", "\U0001f600"),  # a surrogate pair
        ("\\X4\\0001F600\\X0\\", "\U0001f600"),
        ("K\\X\\FCche", "Küche"),  # one ISO 8859-1 byte
        ("K\\S\\|che", "Küche"),  # \S\: '|' (0x7C) + 0x80 = 0xFC
        ("\\PB\\\\S\\1", "ą"),  # ISO 8859-2: 0x31 + 0x80 = 0xB1
        ("Men''s room", "Men's room"),
        ("C:\\\\plans", "C:\\plans"),
        ("Kitchen", "Kitchen"),
        ("", ""),
        ("broken \\X2\\00F\\X0\\ escape", "broken \\X2\\00F\\X0\\ escape"),  # kept as written
    ],
)
def test_decode(raw: str, decoded: str) -> None:
    assert decode_ifc_text(raw) == decoded


@given(st.text(max_size=40))
def test_round_trip_of_x2_encoding(text: str) -> None:
    assert decode_ifc_text(_encode_x2(text).replace("'", "''")) == text
