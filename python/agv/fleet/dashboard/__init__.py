"""The fleet dashboard: every robot of a cell on the map, their orders, released and reserved
nodes, the jobs and each robot's onboard camera, in a browser.

Reads a running master control (agv.fleet.master.Master) through its snapshot; may import the
fleet, the map and the VDA 5050 layer. Nothing below it imports it.
"""

from agv.fleet.dashboard.app import (
    FleetDashboardContext,
    FleetDashboardServer,
    FrameSource,
    create_fleet_dashboard_app,
)

__all__ = [
    "FleetDashboardContext",
    "FleetDashboardServer",
    "FrameSource",
    "create_fleet_dashboard_app",
]
