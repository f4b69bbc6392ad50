"""Text from files and the network, made safe to print on a terminal.

A scenario's name, a mission item's text, a vehicle's STATUSTEXT or a file name can hold
control bytes: ESC sequences (CSI that moves the cursor or recolours, OSC that retitles
the window or, OSC 52, writes the clipboard, DCS), C1 controls (U+0080-U+009F, which some
terminals obey as ESC + letter), BEL, backspace, carriage return. :func:`printable`
escapes every one of them as visible text (``\\u001b``, ``\\u009b``, ``\\u202e``), keeping
``\\n`` and ``\\t`` only where the caller allows them.

Escaped too: Unicode format characters that reorder or hide text (bidi overrides such as
U+202E, zero-width joiners) and lone surrogates, since a terminal would show them wrongly.
"""

from __future__ import annotations

import re
import unicodedata

# C0 (but \t \n, allowed separately), DEL, C1; then bidi controls and other invisible
# format characters (category Cf), line/paragraph separators, and lone surrogates
_UNSAFE = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u2028\u2029\ud800-\udfff]")


def _escape(ch: str) -> str:
    # \uXXXX for all: the form TOML and JSON use too, so `scenario show`'s TOML stays TOML
    return f"\\u{ord(ch):04x}"


def printable(s: object, *, newlines: bool = False, tabs: bool = True) -> str:
    """``s`` (``str()`` of it) with every control character escaped.

    ``newlines``: keep ``\\n`` (multi-line text such as a description); otherwise it is
    escaped like the rest, so that one value stays on one line. ``tabs``: keep ``\\t``.
    """
    text = s if isinstance(s, str) else str(s)
    out = []
    for ch in text:
        if ch == "\n":
            out.append(ch if newlines else "\\n")
        elif ch == "\t":
            out.append(ch if tabs else "\\t")
        elif _UNSAFE.match(ch) or (ord(ch) > 0x9f and unicodedata.category(ch) == "Cf"):
            out.append(_escape(ch))
        else:
            out.append(ch)
    return "".join(out)


def is_printable(s: str, *, newlines: bool = False) -> bool:
    """Whether :func:`printable` would leave ``s`` unchanged."""
    return printable(s, newlines=newlines) == s


__all__ = ["is_printable", "printable"]
