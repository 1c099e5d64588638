"""Marker heatmap: the U-Net run on the normalised grey image at a reduced scale, over
overlapping tiles for a whole image or in small windows around expected markers."""

from __future__ import annotations

import cv2
import numpy as np
import torch

from edge.vision.model import MarkerUNet


def _tiles(length: int, tile_px: int, overlap_px: int, stride: int) -> tuple[int, list[int]]:
    """Equal tile size and start offsets covering `length` px, each tile's core at most tile_px."""
    count = max(1, -(-length // tile_px))
    core = -(-length // count)
    size = min(length, -(-(core + 2 * overlap_px * (count > 1)) // stride) * stride)
    starts = [int(np.clip(i * core - overlap_px, 0, length - size)) for i in range(count)]
    return size, starts


def _run(model: MarkerUNet, batch: np.ndarray) -> np.ndarray:
    """Marker probability (N, H, W) for a batch (N, H, W) of normalised grey images."""
    x_in = torch.from_numpy(np.ascontiguousarray(batch, np.float32))[:, None]
    x_in = x_in.contiguous(memory_format=torch.channels_last)  # the CPU convolutions' fast layout
    with torch.inference_mode():
        return torch.sigmoid(model(x_in))[:, 0].numpy()


def marker_heatmap(
    model: MarkerUNet, normalised: np.ndarray, tile_px: int = 400, overlap_px: int = 32
) -> np.ndarray:
    """Marker probability (H, W) float32 in [0, 1] for a normalised grey image, tile by tile."""
    stride = model.stride
    h, w = normalised.shape
    ph, pw = -(-h // stride) * stride, -(-w // stride) * stride
    padded = cv2.copyMakeBorder(normalised, 0, ph - h, 0, pw - w, cv2.BORDER_REFLECT_101)
    th, ys = _tiles(ph, tile_px, overlap_px, stride)
    tw, xs = _tiles(pw, tile_px, overlap_px, stride)
    prob = _run(model, np.stack([padded[y : y + th, x : x + tw] for y in ys for x in xs]))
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


def window_heat(
    model: MarkerUNet, normalised: np.ndarray, centres_px: np.ndarray, half_px: int
) -> np.ndarray:
    """Marker probability (N, 2 half + 1 rounded up to the stride, same) in windows of the
    normalised image centred on each (x, y) point (reflected at the image border)."""
    size = -(-(2 * half_px + 1) // model.stride) * model.stride
    pad = size
    padded = cv2.copyMakeBorder(normalised, pad, pad, pad, pad, cv2.BORDER_REFLECT_101)
    corners = np.round(np.asarray(centres_px, np.float64)).astype(int) - size // 2 + pad
    return _run(model, np.stack([padded[y : y + size, x : x + size] for x, y in corners]))
