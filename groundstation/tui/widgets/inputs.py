"""Input fields that say why they refuse a key."""

from __future__ import annotations

from typing import Any

from textual.widgets import Input


class IntegerInput(Input):
    """A whole-number field: a key that would not leave a whole number (a letter, a
    point) is refused visibly (the field flashes red, a notice names the key and the
    field) instead of vanishing silently, Textual's default for ``type="integer"``."""

    #: seconds the field stays marked after a refused key
    FLASH_S = 1.5

    def __init__(self, *, what: str = "", **kw: Any) -> None:
        super().__init__(type="integer", **kw)
        self.what = what or (self.id or "this field")
        self.refused: list[str] = []  # every refused insertion, in order
        self._attempt = ""

    def replace(self, text: str, start: int, end: int) -> None:
        self._attempt = text
        super().replace(text, start, end)

    def restricted(self) -> None:
        from groundstation.textsafe import printable

        self.refused.append(self._attempt)
        self.app.bell()
        self.add_class("-refused")
        self.set_timer(self.FLASH_S, lambda: self.remove_class("-refused"))
        self.app.notify(f"{self.what} takes a whole number (digits, a leading sign): "
                        f"{printable(self._attempt)!r} refused", severity="warning", timeout=4)
