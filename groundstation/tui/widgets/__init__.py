"""Widgets of the terminal app: each renders through :mod:`groundstation.tui.formatting`."""

from groundstation.tui.widgets.cost_table import CostTable, VerifyTable
from groundstation.tui.widgets.inputs import IntegerInput
from groundstation.tui.widgets.map_view import MapWidget
from groundstation.tui.widgets.mission_table import MissionTable, WaypointTable
from groundstation.tui.widgets.profile import ProfileWidget
from groundstation.tui.widgets.vehicle_panel import VehiclePanel

__all__ = ["CostTable", "IntegerInput", "MapWidget", "MissionTable", "ProfileWidget", "VehiclePanel", "VerifyTable", "WaypointTable"]
