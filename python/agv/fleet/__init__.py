"""The master control of a fleet: job assignment, traffic control by node and edge
reservation, and VDA 5050 orders to each robot (python -m agv.fleet)."""
