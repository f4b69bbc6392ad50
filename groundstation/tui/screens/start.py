"""Start screen: files from the command line and the bundled scenarios; Enter opens one."""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.screen import Screen
from textual.widgets import Footer, Header, OptionList, Static
from textual.widgets.option_list import Option

from groundstation.pipeline.opening import Entry
from groundstation.textsafe import printable


def entry_prompt(e: Entry) -> Text:
    t = Text()
    t.append(printable(e.title), style="bold")
    t.append(f"  [{e.kind}]\n", style="dim")
    t.append(printable(e.description or "(no description)", newlines=True), style="")
    return t


class StartScreen(Screen):
    """Pick what to open."""

    BINDINGS = [
        Binding("enter", "open_selected", "Open", show=True),
        Binding("o", "open_file", "Open file…"),
        Binding("question_mark", "app.help", "Help"),
        Binding("q", "app.quit_app", "Quit (asks)", show=False),
    ]

    def __init__(self, entries: list[Entry]) -> None:
        super().__init__(id="start")
        self.entries = entries

    def compose(self) -> ComposeResult:
        yield Header(show_clock=False)
        yield Static("Choose a scenario or file (Enter opens, o opens another file, ? help)", id="start-title")
        yield OptionList(*[Option(entry_prompt(e), id=f"e{i}") for i, e in enumerate(self.entries)],
                         id="entries")
        yield Footer()

    def on_mount(self) -> None:
        self.query_one(OptionList).focus()

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        self.app.open_ref(self.entries[event.option_index].ref)  # type: ignore[attr-defined]

    def action_open_selected(self) -> None:
        ol = self.query_one(OptionList)
        if ol.highlighted is not None:
            self.app.open_ref(self.entries[ol.highlighted].ref)  # type: ignore[attr-defined]

    def action_open_file(self) -> None:
        self.app.action_open_file()  # type: ignore[attr-defined]
