"""Marker heatmap of a whole image: the U-Net run at a reduced scale over overlapping tiles."""

from __future__ import annotations

import cv2
import numpy as np
import torch

from edge.vision.model import MarkerUNet


def reduce_image(image_bgr: np.ndarray, width_px: int) -> tuple[np.ndarray, float]:
    """The image as RGB at about width_px wide, and the scale (reduced px per full px)."""
    h, w = image_bgr.shape[:2]
    scale = min(1.0, width_px / w)
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    small = cv2.resize(image_bgr, size, interpolation=cv2.INTER_AREA) if scale < 1 else image_bgr
    return cv2.cvtColor(small, cv2.COLOR_BGR2RGB), size[0] / w


def _tiles(length: int, tile_px: int, overlap_px: int, stride: int) -> tuple[int, list[int]]:
    """Equal tile size and start offsets covering `length` px, each tile's core at most tile_px."""
    count = max(1, -(-length // tile_px))
    core = -(-length // count)
    size = min(length, -(-(core + 2 * overlap_px * (count > 1)) // stride) * stride)
    starts = [int(np.clip(i * core - overlap_px, 0, length - size)) for i in range(count)]
    return size, starts


def marker_heatmap(
    model: MarkerUNet, image_rgb: np.ndarray, tile_px: int = 400, overlap_px: int = 32
) -> np.ndarray:
    """Marker probability (H, W) float32 in [0, 1] for an RGB uint8 image, tile by tile."""
    stride = model.stride
    h, w = image_rgb.shape[:2]
    ph, pw = -(-h // stride) * stride, -(-w // stride) * stride
    padded = cv2.copyMakeBorder(image_rgb, 0, ph - h, 0, pw - w, cv2.BORDER_REFLECT_101)
    th, ys = _tiles(ph, tile_px, overlap_px, stride)
    tw, xs = _tiles(pw, tile_px, overlap_px, stride)
    batch = np.stack([padded[y : y + th, x : x + tw] for y in ys for x in xs])
    # NHWC uint8 -> channels-last float: the layout the CPU convolutions run fastest in
    x_in = torch.from_numpy(batch).permute(0, 3, 1, 2).float().div_(255)
    x_in = x_in.contiguous(memory_format=torch.channels_last)
    with torch.inference_mode():
        prob = torch.sigmoid(model(x_in))[:, 0].numpy()
    out = np.zeros((ph, pw), np.float32)
    k = 0
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            # each tile writes only its core (its overlap with the neighbours is context)
            y0 = 0 if i == 0 else (ys[i - 1] + th + y) // 2 - y
            x0 = 0 if j == 0 else (xs[j - 1] + tw + x) // 2 - x
            out[y + y0 : y + th, x + x0 : x + tw] = prob[k, y0:, x0:]
            k += 1
    return out[:h, :w]
