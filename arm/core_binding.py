"""The arm's door to the C++ core: the solver's types, from the compiled module agv._core.

The C++ core is one extension module (line pipeline, PID and the arm's solver) that the build
installs inside the agv package. This is the only module of arm that imports it, and it imports
nothing else of agv: agv/__init__.py loads only that extension, so importing arm never runs the
Python of agv, and agv's modules import arm, never the other way round.
"""

from agv._core import ArmGeometry, ArmKinematics, ElbowMode, IkStatus, JointAngles, JointLimits

__all__ = ["ArmGeometry", "ArmKinematics", "ElbowMode", "IkStatus", "JointAngles", "JointLimits"]
