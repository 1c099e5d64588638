"""The operator's dashboard: live camera, mission state, plots, map and controls in a browser.

May import the mission (the runner it shows and tunes), the map, the configuration, the edge
client and the sim backend's clock (to pace the simulation). The command line wires it into a
run; neither the mission nor the wiring imports it.
"""

from agv.dashboard.app import DashboardContext, DashboardServer, create_dashboard_app
from agv.dashboard.controls import Controls, RunState, Tuning, TuningError
from agv.dashboard.telemetry import ControlSample, Telemetry

__all__ = [
    "ControlSample",
    "Controls",
    "DashboardContext",
    "DashboardServer",
    "RunState",
    "Telemetry",
    "Tuning",
    "TuningError",
    "create_dashboard_app",
]
