"""Faults planted in a stage's output of the edge pipeline, for the confidence's calibration: what
an answer looks like when a stage got it wrong, whatever today's detector and segmentation catch
by themselves.

- bent fit: a corner marker of a destination with an area moved by some mm and the layout refitted
  to all the markers without any outlier rejection (a wrong marker that a residual gate let
  through bends the grid around it);
- swallowed floor: every segmented area joined with a disc of floor across its outline, somewhere
  or where its inscribed circle touches it (a shadow or stain the segmentation took for paper).

`planted(name, seed)` patches the pipeline's stage while a request runs (the edge service and
its HTTP path stay as they are).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import zlib
from collections.abc import Iterator

import numpy as np
from shapely.geometry import Point, box

import edge.vision.pipeline as pipeline
from edge.config import EdgeConfig
from edge.vision.droppoint import drop_point
from edge.vision.layout import layout_mm
from edge.vision.lens import fit_lens
from edge.vision.markers import MarkerResult
from edge.vision.rectify import corner_indices
from edge.vision.segment import AreaSegmentation

BENT_MM = {"bent_fit_near": (3.0, 8.0), "bent_fit": (8.0, 15.0), "bent_fit_far": (15.0, 30.0)}
SWALLOWED_RADIUS_MM = {
    "swallowed_floor": (12.0, 25.0),
    "swallowed_floor_wide": (25.0, 45.0),
    "swallowed_floor_at_circle": (15.0, 35.0),  # where the inscribed circle touches the outline
}
STAGE_FAULTS = (*BENT_MM, *SWALLOWED_RADIUS_MM)


def stage_rng(name: str, seed: int) -> np.random.Generator:
    """The seeded generator of one stage fault of one scene."""
    return np.random.default_rng([seed, zlib.crc32(f"stage:{name}".encode())])


@dataclasses.dataclass(frozen=True)
class Bend:
    """Which corner of which destination moves, how far (mm on the floor) and where to."""

    destination: int
    corner: int  # 0..3, of the destination's corners that were detected (modulo their count)
    away_mm: float
    angle_rad: float


def bent(markers: MarkerResult, shape: tuple[int, int], how: Bend, cfg: EdgeConfig) -> MarkerResult:
    """The markers with one detected corner of the destination moved, and the lens and layout
    refitted to all the detected ones by plain least squares."""
    found = markers.found & np.isfinite(markers.markers_px).all(axis=1)
    corners = [i for i in corner_indices(how.destination, cfg.marker_columns) if found[i]]
    if not corners or found.sum() < 6:
        return markers
    px = markers.markers_px.copy()
    row = px[: cfg.marker_columns]
    spacing_px = float(np.nanmedian(np.linalg.norm(np.diff(row, axis=0), axis=1)))
    step = how.away_mm * spacing_px / cfg.marker_spacing_mm
    px[corners[how.corner % len(corners)]] += step * np.array(
        [math.cos(how.angle_rad), math.sin(how.angle_rad)]
    )
    layout = layout_mm(cfg.marker_columns, cfg.marker_spacing_mm)
    h, w = shape
    lens, homography, residual_px = fit_lens(layout[found], px[found], w, h)
    return dataclasses.replace(
        markers, markers_px=px, residual_px=residual_px, homography=homography, lens=lens
    )


def swallowed(
    seg: AreaSegmentation, radius_mm: float, at: float | None, cfg: EdgeConfig
) -> AreaSegmentation:
    """The area joined with a disc of radius_mm whose centre lies 0.6 radius outside the outline,
    at the fraction `at` of the outline's length (None: the outline point nearest the drop
    point, where the inscribed circle touches it), clipped to the square."""
    poly = seg.polygon_mm
    parts = getattr(poly, "geoms", [poly])
    largest = max(parts, key=lambda g: g.area)
    ring = largest.exterior
    if at is None:
        pole = drop_point(poly)
        p = ring.interpolate(ring.project(Point(pole.x_mm, pole.y_mm)))
    else:
        p = ring.interpolate(at * ring.length)
    c = largest.centroid
    direction = np.array([p.x - c.x, p.y - c.y])
    direction /= max(float(np.linalg.norm(direction)), 1e-9)
    centre = np.array([p.x, p.y]) + 0.6 * radius_mm * direction
    side = cfg.marker_spacing_mm
    grown = poly.union(Point(*centre).buffer(radius_mm)).intersection(box(0, 0, side, side))
    return dataclasses.replace(seg, polygon_mm=grown, area_mm2=float(grown.area))


@contextlib.contextmanager
def planted(name: str, seed: int, destinations: list[int]) -> Iterator[None]:
    """The pipeline with the named stage fault while the block runs: a bent fit at one of the
    destinations (those that hold an area in the scene), or every segmented area swallowing a
    disc of floor."""
    if name not in STAGE_FAULTS:
        raise ValueError(f"unknown stage fault {name!r} (known: {', '.join(STAGE_FAULTS)})")
    rng = stage_rng(name, seed)
    patches: dict[str, object] = {}
    if name in BENT_MM:
        how = Bend(
            int(destinations[int(rng.integers(len(destinations)))]),
            int(rng.integers(4)),
            float(rng.uniform(*BENT_MM[name])),
            float(rng.uniform(0.0, 2.0 * math.pi)),
        )
        orient = pipeline.orient_markers

        def bent_orient(gray: np.ndarray, found: MarkerResult, cfg: EdgeConfig) -> MarkerResult:
            return bent(orient(gray, found, cfg), gray.shape[:2], how, cfg)

        patches["orient_markers"] = bent_orient
    else:
        radius_mm = float(rng.uniform(*SWALLOWED_RADIUS_MM[name]))
        at = None if name.endswith("_at_circle") else float(rng.uniform(0.0, 1.0))
        segment = pipeline.segment_area

        def swallowing(gray_top: np.ndarray, cfg: EdgeConfig) -> AreaSegmentation | None:
            seg = segment(gray_top, cfg)
            if seg is None or seg.polygon_mm.is_empty:
                return seg
            return swallowed(seg, radius_mm, at, cfg)

        patches["segment_area"] = swallowing
    saved = {attr: getattr(pipeline, attr) for attr in patches}
    try:
        for attr, fn in patches.items():
            setattr(pipeline, attr, fn)
        yield
    finally:
        for attr, fn in saved.items():
            setattr(pipeline, attr, fn)
