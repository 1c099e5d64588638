"""JETANK arm model: geometry, IK front (C++ core), ruckig trajectories, servo bus.

Of agv it imports only the compiled core, through arm.core_binding; agv imports arm, never the
reverse.
"""
