"""The JETANK backend: motor HAT (I2C), SCServo arm, CSI camera through GStreamer (read by
PyGObject, or by OpenCV when built with GStreamer); imported only when chosen. `fake_i2c` is a
PCA9685 behind a fake bus, for tests and the hardware check's dry runs.

Imports the hardware interface, the configuration's jetank section and arm.
"""
