"""Remote-camera rendering: precomputed remap maps from the floor texture, lighting, noise, JPEG."""

from __future__ import annotations

import functools
from collections.abc import Sequence

import cv2
import numpy as np

from agv.sim.cameras import PinholeCamera
from agv.sim.floor import WOOD_BGR, FloorTexture
from agv.sim.lighting import Lighting
from agv.sim.robot_body import Face, fill_polygons

GRID_STEP_PX = 8
NOISE_REF_SIGMA = 16.0


class RemoteRenderer:
    """Renders one camera looking at one floor texture; maps computed once, reused every frame."""

    def __init__(self, camera: PinholeCamera, texture: FloorTexture, lighting: Lighting) -> None:
        self.camera = camera
        self.texture = texture
        self._floor = _floor_grid(camera)
        tex_px = texture.to_px(self._floor.reshape(-1, 2)).reshape(self._floor.shape)
        full = _upsample(tex_px.astype(np.float32), camera.width, camera.height)
        self.map1, self.map2 = cv2.convertMaps(full, None, cv2.CV_16SC2)  # type: ignore[call-overload]
        self.set_lighting(lighting)

    def set_lighting(self, lighting: Lighting) -> None:
        """Change the light (the geometry maps are kept)."""
        self.gain_u8 = _gain_image(self.camera, self._floor, lighting)
        self.noise_beta = lighting.noise_sigma / NOISE_REF_SIGMA

    def render(
        self, seed: int = 0, texture_bgr: np.ndarray | None = None, bodies: Sequence[Face] = ()
    ) -> np.ndarray:
        """Return the BGR frame (H x W x 3) of the texture (or of a given same-size snapshot),
        with bodies standing on the floor (image polygons, see robot_body.remote_polygons)."""
        img = cv2.remap(
            self.texture.image_bgr if texture_bgr is None else texture_bgr,
            self.map1,
            self.map2,
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=WOOD_BGR,
        )
        fill_polygons(img, bodies)
        cv2.multiply(img, self.gain_u8, dst=img, scale=1.0 / 128.0)
        if self.noise_beta > 0.0:
            noise = _noise_field(self.camera.width, self.camera.height)
            off = seed % 16
            cv2.addWeighted(
                img,
                1.0,
                noise[off : off + self.camera.height],
                self.noise_beta,
                -128.0 * self.noise_beta,
                dst=img,
            )
        return img


def encode_jpeg(image_bgr: np.ndarray, quality: int = 90) -> bytes:
    """Encode a BGR image as JPEG bytes."""
    ok, buf = cv2.imencode(".jpg", image_bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError(f"JPEG encoding failed for an image of shape {image_bgr.shape}")
    return buf.tobytes()


def _grid_size(camera: PinholeCamera) -> tuple[int, int]:
    """Return the coarse grid size (cols, rows) that covers the image."""
    return -(-camera.width // GRID_STEP_PX), -(-camera.height // GRID_STEP_PX)


def _floor_grid(camera: PinholeCamera) -> np.ndarray:
    """Return floor points (rows x cols x 2) at coarse pixels u_i = (i + 0.5) step - 0.5."""
    cols, rows = _grid_size(camera)
    s = GRID_STEP_PX
    u = (np.arange(cols) + 0.5) * s - 0.5
    v = (np.arange(rows) + 0.5) * s - 0.5
    uu, vv = np.meshgrid(u, v)
    pts = camera.floor_points(np.stack([uu.ravel(), vv.ravel()], axis=1))
    return pts.reshape(rows, cols, 2)


def _upsample(grid: np.ndarray, width: int, height: int) -> np.ndarray:
    """Resize a coarse grid to full size so that full pixel u lands exactly on sample u / step."""
    rows, cols = grid.shape[:2]
    big = cv2.resize(
        grid, (cols * GRID_STEP_PX, rows * GRID_STEP_PX), interpolation=cv2.INTER_LINEAR
    )
    return np.ascontiguousarray(big[:height, :width])


def _gain_image(camera: PinholeCamera, floor: np.ndarray, lighting: Lighting) -> np.ndarray:
    """Return the per-pixel gain x 128 as a 3-channel uint8 image (light, vignette, colour)."""
    rows, cols = floor.shape[:2]
    gain = lighting.floor_gain(floor)
    v, u = np.mgrid[0:rows, 0:cols].astype(np.float64)
    r2 = ((u - cols / 2) / (cols / 2)) ** 2 + ((v - rows / 2) / (cols / 2)) ** 2
    gain = gain * (1.0 - lighting.vignette * np.clip(r2 / 1.56, 0, 1))
    small = np.stack([gain * g for g in lighting.colour_gain_bgr], axis=-1) * 128.0
    big = _upsample(small.astype(np.float32), camera.width, camera.height)
    return np.clip(big, 0, 255).astype(np.uint8)


@functools.lru_cache(maxsize=2)
def _noise_field(width: int, height: int) -> np.ndarray:
    """Return a fixed seeded noise image (uint8, 128 +- 16 sigma), 16 rows taller than the frame."""
    rng = np.random.default_rng(20240613)
    noise = rng.standard_normal((height + 16, width, 3), dtype=np.float32)
    return np.clip(128.0 + NOISE_REF_SIGMA * noise, 0, 255).astype(np.uint8)
