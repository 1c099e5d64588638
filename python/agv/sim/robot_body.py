"""The robots' bodies as the cameras see them: boxes standing on the floor, projected and filled.

Method: a body is three boxes (two tracks and the hull). A box face is drawn when it faces the
camera (back-face culling), clipped to the half-space in front of the lens (Sutherland and
Hodgman, "Reentrant polygon clipping", CACM 1974), its edges sampled so that the lens' bending
shows, projected through the camera model and filled; far boxes first (the painter's
algorithm), so near ones cover them.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from agv.sim.cameras import FisheyeCamera, PinholeCamera
from agv.sim.kinematics import Pose

BODY_LENGTH_MM = 220.0  # the footprint along the robot's x (forward), centred on its pose
BODY_WIDTH_MM = 160.0  # the footprint along the robot's y, tracks included
BODY_RADIUS_MM = 0.5 * math.hypot(BODY_LENGTH_MM, BODY_WIDTH_MM)
BODY_HEIGHT_MM = 100.0
EDGE_SAMPLES = 4  # points per box edge: the fisheye bends straight edges
NEAR_MM = 5.0  # faces are clipped this far in front of the lens
FAR_MM = 4000.0  # bodies farther from the onboard lens are not drawn (the floor's range too)
MIN_COS_OFF_AXIS = math.cos(math.radians(84.0))  # a body all of whose corners lie farther off
# the lens axis than this is out of the 160-degree picture
FRAME_MARGIN_PX = 4.0  # a body whose corners all project this far outside the frame is skipped
REMOTE_MARGIN = 0.25  # bodies whose centre lies this far (in tan units) beyond the image corner
PIXEL_SHIFT = 4  # fillPoly's fractional bits
PIXEL_LIMIT = 20000.0  # |px| kept below this (far outside any image) before the fixed point

BGR = tuple[int, int, int]
Face = tuple[np.ndarray, BGR]  # an image polygon (N x 2 px) and its colour
Polygons = list[Face]


@dataclass(frozen=True)
class BodyBox:
    """One box of the body in the robot frame (x forward, y left, z up) and its two shades."""

    x_mm: tuple[float, float]
    y_mm: tuple[float, float]
    height_mm: float
    top_bgr: BGR
    side_bgr: BGR


TRACK_TOP_BGR, TRACK_SIDE_BGR = (40, 40, 42), (27, 27, 29)
HULL_TOP_BGR, HULL_SIDE_BGR = (76, 76, 80), (56, 56, 60)
BODY_BOXES = (
    BodyBox((-110.0, 110.0), (45.0, 80.0), 55.0, TRACK_TOP_BGR, TRACK_SIDE_BGR),  # left track
    BodyBox((-110.0, 110.0), (-80.0, -45.0), 55.0, TRACK_TOP_BGR, TRACK_SIDE_BGR),  # right
    BodyBox((-95.0, 95.0), (-45.0, 45.0), BODY_HEIGHT_MM, HULL_TOP_BGR, HULL_SIDE_BGR),  # hull
)
# corner k of a box is (x[k & 1], y[k >> 1 & 1], z[k >> 2]); faces in order round their edge,
# the top first; the bottom never faces a camera above the floor
FACE_CORNERS = np.array([(4, 5, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5), (0, 1, 5, 4), (2, 3, 7, 6)])


def _box_corners(box: BodyBox) -> np.ndarray:
    """Return the box's 8 corners (8 x 3, robot frame, z up)."""
    zs = (0.0, box.height_mm)
    return np.array([[box.x_mm[k & 1], box.y_mm[k >> 1 & 1], zs[k >> 2]] for k in range(8)])


BOX_CORNERS_MM = np.stack([_box_corners(b) for b in BODY_BOXES])  # boxes x 8 x 3


def footprint_mm(pose: Pose) -> np.ndarray:
    """Return the footprint's corners (4 x 2, cell frame), in order round its edge."""
    return footprints_mm(_pose_array([pose]))[0]


def footprints_mm(poses: np.ndarray) -> np.ndarray:
    """Return the footprints' corners (N x 4 x 2, cell frame) of poses (N x 3: x, y, heading)."""
    hx, hy = BODY_LENGTH_MM / 2.0, BODY_WIDTH_MM / 2.0
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    return _to_cell(np.broadcast_to(local, (len(poses), 4, 2)), poses)


def _pose_array(poses: Sequence[Pose]) -> np.ndarray:
    """Return poses as an N x 3 array (x_mm, y_mm, heading_rad)."""
    return np.array([(p.x_mm, p.y_mm, p.heading_rad) for p in poses], dtype=float).reshape(-1, 3)


def _to_cell(xy_mm: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Return robot-frame floor points (N x ... x 2, robot n's in row n) in the cell frame."""
    shape = (len(poses),) + (1,) * (xy_mm.ndim - 2)
    x0, y0 = poses[:, 0].reshape(shape), poses[:, 1].reshape(shape)
    c, s = np.cos(poses[:, 2]).reshape(shape), np.sin(poses[:, 2]).reshape(shape)
    x, y = xy_mm[..., 0], xy_mm[..., 1]
    return np.stack([x0 + c * x + s * y, y0 + s * x - c * y], axis=-1)


def bodies_cell(poses: np.ndarray) -> np.ndarray:
    """Return the bodies' box corners (N x boxes x 8 x 3) in the cell frame (z down)."""
    n = len(poses)
    xy = _to_cell(
        np.broadcast_to(BOX_CORNERS_MM[..., :2], (n, *BOX_CORNERS_MM.shape[:2], 2)), poses
    )
    z = np.broadcast_to(-BOX_CORNERS_MM[..., 2:], (n, *BOX_CORNERS_MM.shape[:2], 1))
    return np.concatenate([xy, z], axis=-1)


def _to_robot(points_cell: np.ndarray, pose: Pose) -> np.ndarray:
    """Return cell-frame points (... x 3, z down) in a robot's frame (z up)."""
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    dx, dy = points_cell[..., 0] - pose.x_mm, points_cell[..., 1] - pose.y_mm
    return np.stack([c * dx + s * dy, s * dx - c * dy, -points_cell[..., 2]], axis=-1)


@dataclass(frozen=True)
class View:
    """A camera as the painter needs it: lens position and viewing axis in the points' frame,
    and the projection of such points (N x 3) to pixels (N x 2)."""

    eye_mm: np.ndarray
    forward: np.ndarray
    project: Callable[[np.ndarray], np.ndarray]


def onboard_polygons(camera: FisheyeCamera, pose: Pose, others: Sequence[Pose]) -> Polygons:
    """Return the other robots' visible faces in the onboard frame of the robot at pose."""
    if not others:
        return []
    view = _onboard_view(camera)
    bodies = _to_robot(bodies_cell(_pose_array(others)), pose)  # N x boxes x 8 x 3
    corners = bodies.reshape(len(others), -1, 3)
    rays = corners - view.eye_mm
    cos_off_axis = (rays @ view.forward) / np.maximum(np.linalg.norm(rays, axis=-1), 1e-9)
    near = np.hypot(*(corners.mean(axis=1)[:, :2] - view.eye_mm[:2]).T) < FAR_MM
    seen = (cos_off_axis > MIN_COS_OFF_AXIS).any(axis=1) & near
    # a body well in front of the lens is drawn inside its corners' box in the picture (the
    # fisheye bends edges away from the centre): none of it shows when that box misses the frame
    ahead = (cos_off_axis > 0.2).all(axis=1) & seen
    if ahead.any():
        px = camera.project(corners[ahead].reshape(-1, 3)).reshape(int(ahead.sum()), -1, 2)
        lo, hi = px.min(axis=1), px.max(axis=1)
        size = np.array([camera.width, camera.height])
        seen[ahead] = ((hi > -FRAME_MARGIN_PX) & (lo < size + FRAME_MARGIN_PX)).all(axis=1)
    return faces_in_view(bodies[seen].reshape(-1, 8, 3), view)


@functools.lru_cache(maxsize=8)
def _onboard_view(camera: FisheyeCamera) -> View:
    """The onboard camera as the painter needs it (robot frame)."""
    return View(np.array(camera.mount_mm), camera.rotation()[:, 2], camera.project)


def remote_polygons(camera: PinholeCamera, poses: Sequence[Pose]) -> Polygons:
    """Return the robots' visible faces in the remote camera's image."""
    if not poses:
        return []
    view = View(camera.centre_mm, camera.rotation[2], camera.project)
    k = camera.camera_matrix
    corner_tan = math.hypot(camera.width / 2.0 / k[0, 0], camera.height / 2.0 / k[1, 1])
    xyh = _pose_array(poses)
    floor = np.concatenate([xyh[:, :2], np.zeros((len(xyh), 1))], axis=1)
    cam = (floor - camera.centre_mm) @ camera.rotation.T
    depth = np.maximum(cam[:, 2], 1e-9)
    # far outside the picture the lens model folds back: those bodies are not drawn
    seen = (cam[:, 2] > 0) & (np.hypot(cam[:, 0], cam[:, 1]) / depth < corner_tan + REMOTE_MARGIN)
    return faces_in_view(bodies_cell(xyh[seen]).reshape(-1, 8, 3), view)


def faces_in_view(boxes: np.ndarray, view: View) -> Polygons:
    """Return the faces (pixel polygon, colour) of boxes (B x 8 x 3, in the view's frame, the
    boxes of each body in BODY_BOXES order) that face the camera, far boxes first."""
    if not len(boxes):
        return []
    kind = np.arange(len(boxes)) % len(BODY_BOXES)
    centres = boxes.mean(axis=1)
    order = np.argsort(-np.linalg.norm(centres - view.eye_mm, axis=1), kind="stable")
    boxes, centres, kind = boxes[order], centres[order], kind[order]
    quads = boxes[:, FACE_CORNERS]  # B x faces x 4 x 3
    middles = quads.mean(axis=2)
    facing = np.einsum("bfk,bfk->bf", middles - centres[:, None], view.eye_mm - middles) > 0
    in_front = (((quads - view.eye_mm) @ view.forward - NEAR_MM) >= 0).all(axis=2)
    whole, cut = np.argwhere(facing & in_front), np.argwhere(facing & ~in_front)
    keys = whole.tolist()  # row-major: far boxes first already
    sizes = [4 * EDGE_SAMPLES] * len(whole)
    points = [_densify(quads[whole[:, 0], whole[:, 1]], EDGE_SAMPLES).reshape(-1, 3)]
    if len(cut):
        for corners, where in _clip_front(quads[cut[:, 0], cut[:, 1]], view):
            keys.extend(cut[where].tolist())
            sizes.extend([corners.shape[1] * EDGE_SAMPLES] * len(corners))
            points.append(_densify(corners, EDGE_SAMPLES).reshape(-1, 3))
    if not keys:
        return []
    px = np.split(view.project(np.concatenate(points)), np.cumsum(sizes)[:-1])
    faces = [(px[i], _shade(int(kind[b]), f)) for i, (b, f) in enumerate(keys)]
    if len(cut):
        faces = [faces[i] for i in sorted(range(len(keys)), key=keys.__getitem__)]
    return faces


def _shade(kind: int, face: int) -> BGR:
    """The colour of one face of a body's box."""
    box = BODY_BOXES[kind]
    return box.top_bgr if face == 0 else box.side_bgr


def _clip_front(quads: np.ndarray, view: View) -> list[tuple[np.ndarray, np.ndarray]]:
    """Return the parts of planar quadrilaterals (K x 4 x 3) at least NEAR_MM in front of the
    lens, grouped by corner count: (polygons M x n x 3, their indices among the K); parts of
    fewer than 3 corners are left out."""
    depth = (quads - view.eye_mm) @ view.forward - NEAR_MM
    previous = [3, 0, 1, 2]
    a, da, b, db = quads[:, previous], depth[:, previous], quads, depth
    crosses = (da >= 0) != (db >= 0)
    t = da / np.where(crosses, da - db, 1.0)
    # per edge a -> b: where it crosses the plane, then b when b is kept (Sutherland-Hodgman)
    candidates = np.stack([a + (b - a) * t[..., None], b], axis=2).reshape(len(quads), 8, 3)
    kept = np.stack([crosses, db >= 0], axis=2).reshape(len(quads), 8)
    counts = kept.sum(axis=1)
    groups = []
    for n in range(3, 9):
        where = np.flatnonzero(counts == n)
        if len(where):
            groups.append((candidates[where][kept[where]].reshape(len(where), n, 3), where))
    return groups


def _densify(polygons: np.ndarray, samples: int) -> np.ndarray:
    """Return closed polygons' outlines (K x N x 3 -> K x N*samples x 3), edge starts included."""
    t = np.arange(samples)[:, None] / samples
    a = polygons
    b = a[:, (np.arange(a.shape[1]) + 1) % a.shape[1]]
    dense = a[:, :, None, :] + (b - a)[:, :, None, :] * t
    return dense.reshape(len(polygons), a.shape[1] * samples, 3)


def fill_polygons(
    image: np.ndarray, polygons: Sequence[Face], mask: np.ndarray | None = None
) -> None:
    """Fill each polygon in its colour (in place, anti-aliased edges); the mask gets 0 there."""
    if not polygons:
        return
    sizes = np.cumsum([len(px) for px, _ in polygons])[:-1]
    every = np.concatenate([px for px, _ in polygons])
    fixed = np.round(np.clip(every, -PIXEL_LIMIT, PIXEL_LIMIT) * (1 << PIXEL_SHIFT))
    for pts, (_, bgr) in zip(np.split(fixed.astype(np.int32), sizes), polygons, strict=True):
        cv2.fillPoly(image, [pts], bgr, cv2.LINE_AA, PIXEL_SHIFT)
        if mask is not None:
            cv2.fillPoly(mask, [pts], 0, cv2.LINE_8, PIXEL_SHIFT)
