"""Drawing of a delivery computation for people: markers, destination squares, the drop area's
outline, the inscribed circle and the drop point, plus the rectified destination; a failed
request's drawing shows what was found before it failed. The labels are placed by a greedy
search around their anchor (as map labelling does, e.g. Christensen, Marks and Shieber 1995):
the first spot, nearest first, whose box covers no drawn shape and no other label, on a dark
box so that they read on any floor."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from edge.config import EdgeConfig
from edge.vision.markers import MarkerResult
from edge.vision.pipeline import DeliveryResult, DestinationResult
from edge.vision.rectify import corner_indices, local_mm_to_top_px, topview

GREEN, ORANGE, RED, CYAN = (60, 200, 60), (0, 160, 255), (40, 40, 230), (230, 200, 0)
OUTLINE = CYAN  # the segmented drop area, as the server saw the paper
OUTLINE_STEP_MM = 4.0  # outline vertices this close, so its straight sides bend with the lens
FONT = cv2.FONT_HERSHEY_SIMPLEX
LABEL_BACKGROUND = (24, 24, 24)  # near black: the label colours all reach a 4.5:1 contrast on it
MESSAGE_BACKGROUND = (30, 30, 150)  # dark red, white text: the error of a failed request
WHITE = (255, 255, 255)
LABEL_PAD_PX = 3
LABEL_RADII_PX = (10, 16, 24, 34, 46, 60, 78, 100, 130)  # distances tried from the anchor
LABEL_DIRECTIONS = ((1, -1), (1, 1), (-1, -1), (-1, 1), (1, 0), (-1, 0), (0, -1), (0, 1))
KEEP_CLEAR_PX = 12  # around a marker's or a drop point's centre: never under a label
MESSAGE_CHARS_PER_LINE = 80


@dataclass(frozen=True)
class Label:
    """A text to place near an anchor point of the drawing (px), in a colour."""

    text: str
    anchor: tuple[float, float]
    colour: tuple[int, int, int]
    scale: float = 0.45


Box = tuple[int, int, int, int]  # x0, y0, x1, y1 (px, exclusive ends)


def outline_rings_mm(polygon_mm: BaseGeometry) -> list[np.ndarray]:
    """Exterior and holes of every part of an area (local mm), densified to OUTLINE_STEP_MM."""
    rings: list[np.ndarray] = []
    if polygon_mm.is_empty:
        return rings
    dense = shapely.segmentize(polygon_mm, OUTLINE_STEP_MM)
    for part in getattr(dense, "geoms", [dense]):
        if not isinstance(part, Polygon):  # a clip can leave a line along the square's edge
            continue
        for ring in [part.exterior, *part.interiors]:
            rings.append(np.asarray(ring.coords)[:, :2])
    return rings


def outline_px(cand: DestinationResult, cfg: EdgeConfig, scale: float) -> list[np.ndarray]:
    """The segmented outline of a candidate (rings) in the drawn photo's pixels: local mm ->
    top-view px -> the image through the view's homography and lens, times the photo's scale."""
    return [
        _local_to_image(ring, cand, cfg) * scale
        for ring in outline_rings_mm(cand.segmentation.polygon_mm)
    ]


def _local_to_image(pts_mm: np.ndarray, cand: DestinationResult, cfg: EdgeConfig) -> np.ndarray:
    """Destination-local mm -> full-resolution image px via the top view and the lens."""
    return cand.view.to_image(local_mm_to_top_px(pts_mm, cfg))


def _draw_candidate(
    img: np.ndarray, cand: DestinationResult, cfg: EdgeConfig, scale: float, chosen: bool
) -> Label:
    """Outline, circle and drop point of one destination on the scaled photo; its label."""
    x0 = cfg.marker_spacing_mm * (cand.destination - 1)
    for pts in outline_px(cand, cfg, scale):
        cv2.polylines(img, [np.round(pts).astype(np.int32)], True, OUTLINE, 2, cv2.LINE_AA)
    t = np.linspace(0, 2 * np.pi, 72)
    centre = np.array([cand.drop.x_mm - x0, cand.drop.y_mm])
    circle = centre + cand.drop.radius_mm * np.stack([np.cos(t), np.sin(t)], 1)
    pts = _local_to_image(circle, cand, cfg) * scale
    colour = GREEN if chosen else ORANGE
    cv2.polylines(img, [np.round(pts).astype(np.int32)], True, colour, 2, cv2.LINE_AA)
    c = _local_to_image(centre[None], cand, cfg)[0] * scale
    cv2.drawMarker(img, (int(c[0]), int(c[1])), colour, cv2.MARKER_CROSS, 16, 2)
    d = cand.drop
    text = f"D{cand.destination} ({d.x_mm:.0f}, {d.y_mm:.0f}) mm r={d.radius_mm:.0f}"
    if not chosen:
        text += f" c={cand.confidence:.2f}"
    return Label(text, (float(c[0]), float(c[1])), colour, 0.5)


def draw_markers(
    img: np.ndarray, markers_px: np.ndarray, recovered: np.ndarray, scale: float, columns: int = 5
) -> list[Label]:
    """Marker centres (green found, orange recovered) and the destination squares; their
    labels (M0..M9)."""
    for k in range(1, columns):
        quad = markers_px[list(corner_indices(k, columns))] * scale
        if np.isfinite(quad).all():
            cv2.polylines(img, [np.round(quad).astype(np.int32)], True, (200, 200, 200), 1)
    labels = []
    for m, p in enumerate(markers_px):
        if np.isfinite(p).all():
            colour = ORANGE if recovered[m] else GREEN
            q = (int(p[0] * scale), int(p[1] * scale))
            cv2.circle(img, q, 8, colour, 2, cv2.LINE_AA)
            labels.append(Label(f"M{m}", (float(q[0]), float(q[1])), colour))
    return labels


def draw_found(
    img: np.ndarray,
    markers: MarkerResult | None,
    candidates: list[DestinationResult],
    chosen: DestinationResult | None,
    cfg: EdgeConfig,
    scale: float,
    message: str = "",
) -> list[Box]:
    """Markers, squares and candidates on the photo, then their labels placed clear of every
    shape and of each other, and the message (an error) on top; returns the label boxes."""
    before = img.copy()
    labels: list[Label] = []
    if markers is not None:
        labels += draw_markers(
            img, markers.markers_px, markers.recovered, scale, cfg.marker_columns
        )
    for cand in candidates:
        labels.append(_draw_candidate(img, cand, cfg, scale, cand is chosen))
    occupied = np.any(img != before, axis=2).astype(np.uint8)  # every pixel a shape drew
    for label in labels:  # the marker or the drop point itself stays visible
        x, y = (int(round(v)) for v in label.anchor)
        cv2.circle(occupied, (x, y), KEEP_CLEAR_PX, 1, -1)
    boxes = [draw_message(img, message)] if message else []
    for box in boxes:
        occupied[box[1] : box[3], box[0] : box[2]] = 1
    return boxes + place_labels(img, labels, occupied)


def draw_message(img: np.ndarray, message: str) -> Box:
    """The message in white on a dark red box at the top left, wrapped; its box."""
    words, lines = message.split(), [""]
    for word in words:
        if lines[-1] and len(lines[-1]) + 1 + len(word) > MESSAGE_CHARS_PER_LINE:
            lines.append("")
        lines[-1] = f"{lines[-1]} {word}".strip()
    lines = lines[:4]
    sizes = [cv2.getTextSize(line, FONT, 0.55, 1) for line in lines]
    line_h = max(h + b for (_, h), b in sizes) + 4
    width = min(img.shape[1], max(w for (w, _), _ in sizes) + 2 * LABEL_PAD_PX + 4)
    box = (0, 0, width, min(img.shape[0], line_h * len(lines) + 2 * LABEL_PAD_PX))
    cv2.rectangle(img, box[:2], (box[2] - 1, box[3] - 1), MESSAGE_BACKGROUND, -1)
    for i, line in enumerate(lines):
        y = LABEL_PAD_PX + (i + 1) * line_h - 6
        cv2.putText(img, line, (LABEL_PAD_PX + 2, y), FONT, 0.55, WHITE, 1, cv2.LINE_AA)
    return box


def place_labels(img: np.ndarray, labels: list[Label], occupied: np.ndarray) -> list[Box]:
    """Draw each label on a dark box near its anchor: the nearest spot whose box covers no
    occupied pixel (the least covered one if none is free), joined to the anchor by a thin
    line when it had to move away. The boxes are occupied in turn; returns them."""
    taken = occupied.astype(np.uint8).copy()
    boxes = []
    for label in labels:
        (tw, th), base = cv2.getTextSize(label.text, FONT, label.scale, 1)
        w, h = tw + 2 * LABEL_PAD_PX, th + base + 2 * LABEL_PAD_PX
        x0, y0, moved = _free_spot(taken, label.anchor, w, h)
        box = (x0, y0, x0 + w, y0 + h)
        if moved:
            ax, ay = (int(round(v)) for v in label.anchor)
            near = (min(max(ax, x0), x0 + w - 1), min(max(ay, y0), y0 + h - 1))
            cv2.line(img, (ax, ay), near, label.colour, 1, cv2.LINE_AA)
        cv2.rectangle(img, (x0, y0), (x0 + w - 1, y0 + h - 1), LABEL_BACKGROUND, -1)
        origin = (x0 + LABEL_PAD_PX, y0 + LABEL_PAD_PX + th)
        cv2.putText(img, label.text, origin, FONT, label.scale, label.colour, 1, cv2.LINE_AA)
        taken[max(0, y0 - 2) : y0 + h + 2, max(0, x0 - 2) : x0 + w + 2] = 1
        boxes.append(box)
    return boxes


def _free_spot(
    taken: np.ndarray, anchor: tuple[float, float], w: int, h: int
) -> tuple[int, int, bool]:
    """Top left of the nearest w x h box inside the image, beside the anchor, that covers no
    taken pixel (else the least covered); and whether it is beyond the first ring."""
    rows, cols = taken.shape
    area = cv2.integral(taken)  # (rows + 1, cols + 1): O(1) coverage of any box
    best: tuple[int, int, int, bool] | None = None
    for i, r in enumerate(LABEL_RADII_PX):
        for dx, dy in LABEL_DIRECTIONS:
            x0 = int(round(anchor[0] + dx * r)) - (w if dx < 0 else w // 2 if dx == 0 else 0)
            y0 = int(round(anchor[1] + dy * r)) - (h if dy < 0 else h // 2 if dy == 0 else 0)
            if x0 < 0 or y0 < 0 or x0 + w > cols or y0 + h > rows:
                continue
            cover = int(area[y0 + h, x0 + w] - area[y0, x0 + w] - area[y0 + h, x0] + area[y0, x0])
            if best is None or cover < best[0]:
                best = (cover, x0, y0, i > 0)
            if cover == 0:
                return x0, y0, i > 0
    if best is None:  # a label wider than the image: at its left edge
        return 0, max(0, min(rows - h, int(anchor[1]))), True
    return best[1], best[2], best[3]


def render(
    image_small_bgr: np.ndarray,
    scale: float,
    result: DeliveryResult | None,
    cfg: EdgeConfig,
    image_full_bgr: np.ndarray | None = None,
    message: str = "",
) -> np.ndarray:
    """The annotated photo (and the chosen destination's top view beside it) as BGR."""
    img = image_small_bgr.copy()
    if result is None:
        draw_found(img, None, [], None, cfg, scale, message)
        return img
    draw_found(img, result.markers, result.candidates, result.chosen, cfg, scale, message)
    if image_full_bgr is not None:
        view = topview(image_full_bgr, result.chosen.view)
    else:  # only the small copy is kept: sample it through the scaled view
        view = topview(image_small_bgr, result.chosen.view.scaled(scale))
    view = np.clip(view, 0, 255).astype(np.uint8)
    view = cv2.cvtColor(view, cv2.COLOR_GRAY2BGR)
    m = cfg.topview_margin_mm
    s = view.shape[0] / (cfg.marker_spacing_mm + 2 * m)  # the drawn view's own scale
    for ring in outline_rings_mm(result.chosen.segmentation.polygon_mm):
        pts = (ring + m) * s - 0.5
        cv2.polylines(view, [np.round(pts).astype(np.int32)], True, OUTLINE, 2, cv2.LINE_AA)
    x0 = cfg.marker_spacing_mm * (result.chosen.destination - 1)
    centre = ((result.chosen.drop.x_mm - x0 + m) * s - 0.5, (result.chosen.drop.y_mm + m) * s - 0.5)
    cv2.circle(
        view,
        (int(centre[0]), int(centre[1])),
        int(result.chosen.drop.radius_mm * s),
        GREEN,
        2,
        cv2.LINE_AA,
    )
    cv2.drawMarker(view, (int(centre[0]), int(centre[1])), GREEN, cv2.MARKER_CROSS, 16, 2)
    h = img.shape[0]
    view = cv2.resize(view, (h, h), interpolation=cv2.INTER_AREA)
    return np.concatenate([img, view], axis=1)


def render_failure(
    image_small_bgr: np.ndarray,
    markers: MarkerResult | None,
    candidates: list[DestinationResult],
    cfg: EdgeConfig,
    scale: float,
    message: str,
) -> np.ndarray:
    """The drawing of a failed request: the photo with the markers, squares and candidate
    outlines found before the failure (none chosen), and the error."""
    img = image_small_bgr.copy()
    draw_found(img, markers, candidates, None, cfg, scale, message)
    return img


def encode_png(image_bgr: np.ndarray) -> bytes:
    """PNG bytes of a BGR image."""
    ok, buf = cv2.imencode(".png", image_bgr, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise ValueError(f"PNG encoding failed for an image of shape {image_bgr.shape}")
    return buf.tobytes()
