"""Real-time plumbing of the robot loop: fixed-rate loop, latest-frame reader, motor watchdog.

Imports only the hardware interface.
"""
