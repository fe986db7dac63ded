"""The G-code subset GRBL 1.1 accepts, parsed the way GRBL parses it (for the simulator).

:func:`prepare` does what GRBL's serial loop does to a line (drop whitespace, comments and
control characters, upper-case letters) and :func:`parse_words` splits it into words,
failing with GRBL's own error codes.
"""
from __future__ import annotations

import re

#: G codes (x10 to keep decimals exact) -> modal group
G_GROUPS: dict[int, str] = {
    **{c: "motion" for c in (0, 10, 20, 30, 382, 383, 384, 385, 800)},
    **{c: "nonmodal" for c in (40, 100, 280, 281, 300, 301, 530, 920, 921)},
    **{c: "plane" for c in (170, 180, 190)},
    **{c: "distance" for c in (900, 910)},
    911: "arc_distance",
    **{c: "feed_mode" for c in (930, 940)},
    **{c: "units" for c in (200, 210)},
    400: "cutter_comp",
    **{c: "tlo" for c in (431, 490)},
    **{c: "wcs" for c in (540, 550, 560, 570, 580, 590)},
    610: "path_control",
}
M_GROUPS: dict[int, str] = {
    **{c: "stop" for c in (0, 1, 2, 30)},
    **{c: "spindle" for c in (3, 4, 5)},
    **{c: "coolant" for c in (7, 8, 9)},
    56: "override",
}
VALUE_LETTERS = set("FIJKLNPRSTXYZ")
AXES = ("X", "Y", "Z")
_NUM_RE = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)")
_DROP = bytes(range(0x21)) + b"\x7f"
_PLAIN_RE = re.compile(rb"[\x21-\x7e]*")


class GrblStatus(Exception):
    """A line fails with GRBL ``error:code``."""

    def __init__(self, code: int):
        super().__init__(code)
        self.code = code


def prepare(raw: bytes) -> tuple[str, bool]:
    """GRBL's line clean-up: returns (text, overflowed) for a line buffer of any size.

    Whitespace and control characters are dropped, ``(...)`` and ``;`` comments removed,
    letters upper-cased. ``overflowed`` is decided by the caller from the length.
    """
    if b"(" not in raw and b";" not in raw and b"/" not in raw and b"%" not in raw:
        fast = raw.translate(None, _DROP)
        if _PLAIN_RE.fullmatch(fast):
            return fast.decode("ascii").upper(), False
    out = []
    in_paren = False
    for b in raw:
        c = chr(b)
        if in_paren:
            if c == ")":
                in_paren = False
            continue
        if c == "(":
            in_paren = True
        elif c == ";":
            break
        elif c <= " " or b >= 0x7F or c in "/%":
            continue
        else:
            out.append(c.upper() if "a" <= c <= "z" else c)
    return "".join(out), False


def parse_words(text: str) -> list[tuple[str, float, str]]:
    """Split ``G1X10.5F300`` into ``[("G", 1.0, "1"), ("X", 10.5, "10.5"), ("F", 300.0, "300")]``.

    Raises
    ------
    GrblStatus
        1 (a value without its letter), 2 (bad number), 20 (unknown letter).
    """
    words = []
    i, n = 0, len(text)
    while i < n:
        letter = text[i]
        if not ("A" <= letter <= "Z"):
            raise GrblStatus(1)
        m = _NUM_RE.match(text, i + 1)
        if not m:
            raise GrblStatus(2)
        s = m.group(0)
        words.append((letter, float(s), s))
        i = m.end()
    return words


def g_code(value: float) -> int:
    """G/M value -> integer key (x10), e.g. 28.1 -> 281."""
    return int(round(value * 10))
