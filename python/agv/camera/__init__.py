"""The remote camera server: GET /capture (JPEG), GET /healthz and an index at GET / over sim,
file or picamera2, served by the standard library's http.server (no web framework).

Of agv it imports only the sim (its sim backend renders a SimWorld's remote camera).
"""

from agv.camera.backends import (
    BackendError,
    FileBackend,
    FrameSource,
    Picamera2Backend,
    SimBackend,
    make_backend,
)
from agv.camera.server import (
    CameraHTTPServer,
    CameraServer,
    create_server,
    serve_in_background,
    start_sim_camera_server,
)

__all__ = [
    "BackendError",
    "CameraHTTPServer",
    "CameraServer",
    "FileBackend",
    "FrameSource",
    "Picamera2Backend",
    "SimBackend",
    "create_server",
    "make_backend",
    "serve_in_background",
    "start_sim_camera_server",
]
