"""Hardware backends behind one small interface: `sim` (default) and `jetank`.

`interface` (wheels, camera, arm, clock: all the mission sees) and `wall_clock` import only arm;
the `sim` backend adds agv.sim and agv.map, the `jetank` backend agv.config (its own section).
The mission imports only the interface; the wiring chooses the backend.
"""
