"""The mission aboard as a table (current item marked from MISSION_CURRENT, reached
items ticked) and the active path's waypoints for editing."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

from textual.binding import Binding
from textual.message import Message
from textual.widgets import DataTable

from groundstation.tui import formatting as fm


class MissionTable(DataTable):
    """One row per mission item (key: its seq); the row cursor picks the item to jump to."""

    BINDINGS = [Binding("J", "screen.jump", "Jump to the selected item", show=False)]

    def __init__(self, **kw: Any) -> None:
        super().__init__(cursor_type="row", zebra_stripes=True, **kw)
        self.items: tuple[Any, ...] = ()
        self.current = -1
        self.reached: frozenset[int] = frozenset()

    def on_mount(self) -> None:
        self.add_column(fm.MISSION_COLUMNS[0], width=1, key="mark")  # fixed: marks come later
        self.add_columns(*fm.MISSION_COLUMNS[1:])

    def show_mission(self, items: Sequence[Any], *, cruise_mps: float) -> None:
        self.clear()
        self.items = tuple(items)
        self.current, self.reached = -1, frozenset()
        for row in fm.mission_rows(items, cruise_mps=cruise_mps):
            self.add_row(*row, key=row[1])

    def show_progress(self, current: int, reached: Iterable[int]) -> None:
        """Mark the current and reached items (only the rows that changed)."""
        reached = frozenset(reached)
        if (current, reached) == (self.current, self.reached) or not self.items:
            return
        changed = {self.current, current} | (reached ^ self.reached)
        self.current, self.reached = current, reached
        col = "mark"
        for seq in changed:
            if 0 <= seq < len(self.items):
                self.update_cell(str(seq), col, fm.mission_mark(seq, current, reached))

    @property
    def selected_seq(self) -> int | None:
        if not self.items or self.cursor_row < 0:
            return None
        return int(self.get_row_at(self.cursor_row)[1])


class WaypointTable(DataTable):
    """The active path's waypoints; Enter moves the selected one, i inserts after it,
    Delete removes it (each edit checked by the pipeline at once)."""

    BINDINGS = [
        Binding("enter", "edit('move')", "Move the selected waypoint", show=False),
        Binding("i,insert", "edit('insert')", "Insert a waypoint after the selected one", show=False),
        Binding("delete,D", "edit('delete')", "Delete the selected waypoint", show=False),
    ]

    class Edit(Message):
        def __init__(self, op: str, index: int) -> None:
            super().__init__()
            self.op, self.index = op, index

    def __init__(self, **kw: Any) -> None:
        super().__init__(cursor_type="row", zebra_stripes=True, **kw)

    def on_mount(self) -> None:
        self.add_columns(*fm.WAYPOINT_COLUMNS)

    def show_path(self, scenario: Any, path: Any) -> None:
        row = self.cursor_row
        self.clear()
        if path is None:
            return
        for r in fm.waypoint_rows(scenario, path):
            self.add_row(*r, key=r[0])
        if self.row_count:
            self.move_cursor(row=min(max(row, 0), self.row_count - 1))

    def action_edit(self, op: str) -> None:
        if self.row_count:
            self.post_message(self.Edit(op, self.cursor_row))
