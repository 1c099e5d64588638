"""Training of the marker U-Net: `python -m edge.train` (`trainer`) from the master sample and
drawn markers (`data`); writes the shipped weights file and its metrics.

It may import `edge.vision` (the model); nothing in the server imports it.
"""
