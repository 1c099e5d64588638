"""The image algorithms of the edge server: the U-Net marker model and its heat map, marker
candidates, saddle refinement, the marker layout and lens fit, rectification of a destination,
segmentation of its drop area, the drop point, confidence, the drawing of a result, and
`pipeline.compute_delivery`, which runs them on one photo.

No HTTP and no Flask: it may import numpy, OpenCV, torch and shapely, and of this project only
`edge.errors` and `edge.config`.
"""
