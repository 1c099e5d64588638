"""The simulated cell: floor texture, cameras, drop areas with exact truth, the robot world.

Draws the cell from agv.map, the only other part of agv it imports. The mission never imports
it; the hardware's sim backend, the camera server and the wiring do.
"""
