"""The JETANK backend: motor HAT (I2C), SCServo arm, GStreamer camera; imported only when chosen.

Imports the hardware interface, the configuration's jetank section and arm.
"""
