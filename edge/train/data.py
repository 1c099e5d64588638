"""Training samples for the marker U-Net: the paper's random crops of the master sample, plus
procedurally drawn cross-hair markers on a wood-like or grey floor, some partly covered (a
finger), all under wide photometric augmentation (edge.train.photometric). The label of a
covered marker is its whole disc, so the heat map stays centred on it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from edge.train.photometric import photometric

DATA_DIR = Path(__file__).parents[1] / "data"
MASTER_MARKER_RADIUS_PX = 35.7  # the label's disc in master.png
RADIUS_RANGE_PX = (2.8, 16.0)  # marker radius in a sample: the scales the server runs the model at


@dataclass(frozen=True)
class Sample:
    """One training pair: an RGB uint8 image (S, S, 3) and a 0/1 uint8 marker mask (S, S)."""

    image_rgb: np.ndarray
    mask: np.ndarray


def load_master(data_dir: Path = DATA_DIR) -> tuple[np.ndarray, np.ndarray]:
    """The master photo (RGB) and its label resized to the photo's size (0/1 mask)."""
    image = cv2.imread(str(data_dir / "master.png"), cv2.IMREAD_COLOR)
    label = cv2.imread(str(data_dir / "master_label.png"), cv2.IMREAD_GRAYSCALE)
    if image is None or label is None:
        raise FileNotFoundError(f"master.png / master_label.png missing in {data_dir}")
    label = cv2.resize(label, (image.shape[1], image.shape[0]), interpolation=cv2.INTER_LINEAR)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB), (label > 127).astype(np.uint8)


def _rect_affine(center: np.ndarray, side_px: float, aspect: float, angle_rad: float, size: int):
    """Affine map from a (size x size) output onto a rotated rectangle of the source."""
    w, h = side_px * np.sqrt(aspect), side_px / np.sqrt(aspect)
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    ex, ey = np.array([c, s]) * w / size, np.array([-s, c]) * h / size
    origin = center - ex * size / 2 - ey * size / 2
    return np.array([[ex[0], ey[0], origin[0]], [ex[1], ey[1], origin[1]]], dtype=np.float64)


def master_crop(image: np.ndarray, mask: np.ndarray, rng: np.random.Generator, size: int = 256):
    """A random rectangle of random size and orientation from the master pair, resized to size
    (the marker at a radius in RADIUS_RANGE_PX), sometimes partly covered."""
    h, w = mask.shape
    side = MASTER_MARKER_RADIUS_PX * size / _radius(rng)
    if rng.random() < 0.7:  # usually keep the marker in view, otherwise a plain negative
        ys, xs = np.nonzero(mask)
        center = np.array([xs.mean(), ys.mean()]) + rng.uniform(-0.4, 0.4, 2) * min(side, w)
    else:
        center = rng.uniform([0, 0], [w, h])
    m = _rect_affine(center, side, float(rng.uniform(0.8, 1.25)), rng.uniform(0, 2 * np.pi), size)
    flags = cv2.WARP_INVERSE_MAP | cv2.INTER_AREA
    img = cv2.warpAffine(image, m, (size, size), flags=flags, borderMode=cv2.BORDER_REFLECT_101)
    lab = cv2.warpAffine(
        mask * 255,
        m,
        (size, size),
        flags=cv2.WARP_INVERSE_MAP | cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REFLECT_101,
    )
    lab = (lab > 127).astype(np.uint8)
    if rng.random() < 0.3:
        f = img.astype(np.float32) / 255
        n, _, stats, cents = cv2.connectedComponentsWithStats(lab)
        discs = [(*cents[i], float(np.sqrt(stats[i][4] / np.pi))) for i in range(1, n)]
        _cover(f, discs, rng)
        img = (np.clip(f, 0, 1) * 255).astype(np.uint8)
    return Sample(photometric(img, rng), lab)


def _radius(rng: np.random.Generator) -> float:
    """A marker radius (px), log-uniform over RADIUS_RANGE_PX."""
    return float(np.exp(rng.uniform(*np.log(RADIUS_RANGE_PX))))


def _cover(img: np.ndarray, discs: list[tuple[float, float, float]], rng) -> None:
    """Cover 20-60 % of some markers (centre x, y, radius) with a finger-like bar, in place."""
    for cx, cy, r in discs:
        if rng.random() > 0.3:
            continue
        angle = rng.uniform(0, 2 * np.pi)
        d = np.array([np.cos(angle), np.sin(angle)])
        thick = max(2, int(rng.uniform(1.5, 2.6) * r))
        cap = np.array([cx, cy]) - d * (rng.uniform(0.1, 0.6) * r + thick / 2)
        far = cap - d * 8 * r
        colour = tuple(float(v) for v in rng.uniform(0.3, 0.95, 3))
        cv2.line(img, (int(far[0]), int(far[1])), (int(cap[0]), int(cap[1])), colour, thick)
        cv2.circle(img, (int(cap[0]), int(cap[1])), thick // 2, colour, -1)


def _wood(size: int, rng: np.random.Generator) -> np.ndarray:
    """A wood-like floor texture (float RGB in [0, 1])."""
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    ang = rng.uniform(0, np.pi)
    t = xx * np.cos(ang) + yy * np.sin(ang)
    n = cv2.resize(rng.random((8, 8)).astype(np.float32), (size, size))
    grain = 0.5 + 0.5 * np.sin(t * rng.uniform(0.05, 0.4) + 6 * n)
    base = np.array([rng.uniform(0.75, 0.95), rng.uniform(0.5, 0.7), rng.uniform(0.25, 0.45)])
    img = base[None, None, :] * (0.8 + 0.2 * grain[..., None])
    return np.clip(img, 0, 1).astype(np.float32)


def _draw_marker(img: np.ndarray, mask: np.ndarray, center, radius: float, rng) -> None:
    """A cross-hair disc (black/white quadrants, with or without a black rim) seen slightly
    obliquely, and its mask."""
    size = img.shape[0]
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    squash, tilt, phase = rng.uniform(0.75, 1.0), rng.uniform(0, np.pi), rng.uniform(0, np.pi)
    dx, dy = xx - center[0], yy - center[1]
    a = dx * np.cos(tilt) + dy * np.sin(tilt)
    b = (-dx * np.sin(tilt) + dy * np.cos(tilt)) / squash
    r2 = a * a + b * b
    inside = r2 <= radius * radius
    quadrant = (np.sin(np.arctan2(b, a) * 2 + phase) > 0) ^ (rng.random() < 0.5)
    white, black = rng.uniform(0.7, 1.0), rng.uniform(0.0, 0.15)
    tone = np.where(quadrant, white, black).astype(np.float32)
    if rng.random() < 0.6:
        tone[r2 > (radius * rng.uniform(0.82, 0.92)) ** 2] = black
    img[inside] = tone[inside][:, None] * np.array([1.0, rng.uniform(0.9, 1), rng.uniform(0.85, 1)])
    mask[inside] = 1


def _draw_distractors(img: np.ndarray, rng: np.random.Generator) -> None:
    """Dark tape bands and irregular dark paper shapes (the non-marker dark things)."""
    size = img.shape[0]
    for _ in range(rng.integers(0, 3)):
        p = rng.uniform(0, size, 2)
        d = rng.uniform(-1, 1, 2)
        q = p + d / (np.linalg.norm(d) + 1e-9) * size * 2
        width = int(rng.uniform(3, 30))
        cv2.line(
            img,
            tuple(int(v) for v in p - (q - p)),
            tuple(int(v) for v in q),
            (rng.uniform(0.02, 0.15),) * 3,
            width,
        )
    for _ in range(rng.integers(0, 3)):
        c = rng.uniform(0, size, 2)
        r = rng.uniform(10, 80)
        angles = np.sort(rng.uniform(0, 2 * np.pi, rng.integers(5, 10)))
        pts = c + np.stack([np.cos(angles), np.sin(angles)], 1) * r * rng.uniform(
            0.5, 1.2, (len(angles), 1)
        )
        cv2.fillPoly(img, [pts.astype(np.int32)], (rng.uniform(0.03, 0.2),) * 3)


def procedural_sample(rng: np.random.Generator, size: int = 256) -> Sample:
    """Wood or grey floor, tape, dark shapes and 0-5 markers (RADIUS_RANGE_PX), some partly
    covered, with a camera look."""
    img = _wood(size, rng)
    if rng.random() < 0.3:
        img = np.repeat(img.mean(axis=2, keepdims=True), 3, axis=2) * rng.uniform(0.6, 1.2)
    _draw_distractors(img, rng)
    mask = np.zeros((size, size), np.uint8)
    discs = []
    for _ in range(rng.integers(0, 6)):
        radius = _radius(rng)
        centre = rng.uniform(-radius, size + radius, 2)
        _draw_marker(img, mask, centre, radius, rng)
        discs.append((float(centre[0]), float(centre[1]), radius))
    _cover(img, discs, rng)
    img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.3, 1.2))
    return Sample(photometric((np.clip(img, 0, 1) * 255).astype(np.uint8), rng), mask)


def folder_samples(folder: Path, size: int = 256) -> list[Sample]:
    """Extra samples from a folder of NAME.png + NAME_mask.png pairs (e.g. simulator crops)."""
    out = []
    for mask_path in sorted(folder.glob("*_mask.png")):
        img = cv2.imread(str(mask_path).replace("_mask.png", ".png"), cv2.IMREAD_COLOR)
        mask = cv2.imread(str(mask_path), cv2.IMREAD_GRAYSCALE)
        if img is None or mask is None:
            raise FileNotFoundError(f"unreadable training pair: {mask_path}")
        img = cv2.resize(
            cv2.cvtColor(img, cv2.COLOR_BGR2RGB), (size, size), interpolation=cv2.INTER_AREA
        )
        mask = cv2.resize(mask, (size, size), interpolation=cv2.INTER_NEAREST)
        out.append(Sample(img, (mask > 127).astype(np.uint8)))
    return out


def build_dataset(n_master: int, n_procedural: int, seed: int, size: int = 256) -> list[Sample]:
    """n_master crops of the master pair followed by n_procedural drawn samples (seeded)."""
    rng = np.random.default_rng(seed)
    image, mask = load_master()
    samples = [master_crop(image, mask, rng, size) for _ in range(n_master)]
    samples += [procedural_sample(rng, size) for _ in range(n_procedural)]
    return samples
