"""Write sample onboard and remote-camera frames of the simulated cell to image files.

`python tools/render_samples.py --out samples` writes a strip of onboard frames along the route to
destination 2, single onboard frames, a full-resolution remote JPEG and a small remote preview.
`--readme` also refreshes the two small images the README shows (docs/images/).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import cv2
import numpy as np

from agv.map import default_map_path, load_map, plan_route
from agv.sim.world import SimWorld

README_DIR = Path(__file__).resolve().parents[1] / "docs" / "images"


def onboard_poses(world: SimWorld) -> list[tuple[str, tuple[float, float, float]]]:
    """Return named poses along the route to destination 2: start, junctions, terminal."""
    route = plan_route(world.cell_map, 2)
    sx, sy, sh = world.cell_map.source_pose()
    (j1, j2) = route.outbound.steps
    tx, ty = route.terminal_mm
    return [
        ("start", (sx, sy, sh)),
        ("before_junction", (j1.position_mm[0] - 150.0, j1.position_mm[1], 0.0)),
        ("at_right_branch", (j2.position_mm[0] - 90.0, j2.position_mm[1], 0.0)),
        ("branch_turned", (j2.position_mm[0], j2.position_mm[1] + 60.0, math.pi / 2)),
        ("terminal", (tx, ty - 150.0, math.pi / 2)),
    ]


def write(path: Path, image: np.ndarray, params: list[int] | None = None) -> None:
    """Write an image file, creating its folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image, params or []):
        raise OSError(f"could not write {path}")


def main() -> None:
    """Render the samples and say where they went."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("samples"))
    parser.add_argument("--map", type=Path, default=default_map_path())
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--readme", action="store_true", help="also write docs/images/")
    args = parser.parse_args()
    world = SimWorld(load_map(args.map), seed=args.seed)
    for k in (1, 2, 3, 4):
        world.lay_drop_area(k)
    world.place_object(*world.drop_areas[1].drop_point_mm)
    frames = []
    for name, pose in onboard_poses(world):
        world.set_pose(*pose)
        frame = world.render_onboard()
        write(args.out / f"onboard_{name}.png", frame)
        frames.append(frame)
    strip = np.hstack(frames)
    write(args.out / "onboard_strip.png", strip)
    jpeg = world.render_remote_jpeg()
    (args.out / "remote_full.jpg").write_bytes(jpeg)
    preview = world.render_remote(1024)
    write(args.out / "remote_preview.jpg", preview, [cv2.IMWRITE_JPEG_QUALITY, 85])
    written = sorted(p.name for p in args.out.iterdir())
    if args.readme:
        write(README_DIR / "onboard_strip.jpg", strip, [cv2.IMWRITE_JPEG_QUALITY, 88])
        write(README_DIR / "remote_preview.jpg", preview, [cv2.IMWRITE_JPEG_QUALITY, 82])
        written += ["docs/images/onboard_strip.jpg", "docs/images/remote_preview.jpg"]
    print(f"wrote to {args.out}: " + ", ".join(written))


if __name__ == "__main__":
    main()
