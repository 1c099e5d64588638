"""The delivery mission: route execution, junctions, turns, terminals, placement, state machine.

May import the map, the configuration, the hardware interface, the runtime, the typed fronts of
the C++ core (agv.control, agv.vision), the edge client and arm; never the sim, a hardware
backend, the dashboard or the wiring, so it runs the same in the sim and on the robot.
"""
