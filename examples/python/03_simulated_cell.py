"""Example 3: the simulated cell (agv.sim): the default map, a route and the two cameras.

Loads the default map, plans the route from the source to destination 3 and back, lays a drop
area there, then writes one onboard frame (300 x 300, at the source) and a small remote frame to
a folder: the first argument, or /tmp/agv-examples/03_simulated_cell.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2

from agv.map import default_map_path, load_map, plan_route
from agv.sim.world import SimWorld

DESTINATION = 3
REMOTE_WIDTH_PX = 820


def main(argv: list[str]) -> int:
    """Plan, render and write the frames; prints the route and the file names."""
    out_dir = Path(argv[0] if argv else "/tmp/agv-examples/03_simulated_cell")
    out_dir.mkdir(parents=True, exist_ok=True)
    cell_map = load_map(default_map_path())
    route = plan_route(cell_map, DESTINATION)
    print(f"map '{cell_map.name}': {len(cell_map.nodes)} nodes, junctions {cell_map.junctions()}")
    steps = ", ".join(f"{s.junction} {s.action.value}" for s in route.outbound.steps)
    print(f"route to destination {DESTINATION} (terminal {route.terminal}): {steps}")
    print(f"outbound {route.outbound.length_mm:.0f} mm, back {route.back.length_mm:.0f} mm")

    world = SimWorld(cell_map, seed=0)
    area = world.lay_drop_area(DESTINATION, rng_or_seed=7)
    x_mm, y_mm = area.drop_point_mm
    print(f"drop area '{area.kind}': true drop point ({x_mm:.1f}, {y_mm:.1f}) mm")
    onboard = world.render_onboard()
    remote = world.render_remote(width=REMOTE_WIDTH_PX)
    onboard_path, remote_path = out_dir / "onboard.png", out_dir / "remote.jpg"
    cv2.imwrite(str(onboard_path), onboard)
    cv2.imwrite(str(remote_path), remote)
    print(f"wrote {onboard_path} {onboard.shape} and {remote_path} {remote.shape}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
