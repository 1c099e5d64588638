"""One typed configuration of the edge server; every number carries its unit in its name."""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

ENV_PREFIX = "EDGE_"
PATHS_SIDES = ("auto", "top", "bottom")


@dataclass(frozen=True)
class EdgeConfig:
    """Settings of the edge server (layout, camera, limits, pipeline numbers)."""

    # layout of the cell (docs/frames.md)
    marker_spacing_mm: float = 280.0
    marker_columns: int = 5
    marker_radius_mm: float = 15.0
    destinations: int = 4
    # camera access
    camera_url: str = "http://127.0.0.1:8000"
    camera_allow_list: tuple[str, ...] = ()
    camera_connect_timeout_s: float = 2.0
    camera_read_timeout_s: float = 5.0
    camera_total_timeout_s: float = 8.0
    max_image_bytes: int = 25_000_000
    max_image_pixels: int = 40_000_000
    # marker detection
    weights_path: str = ""
    torch_threads: int = 2
    opencv_threads: int = -1  # -1: OpenCV's own choice; gunicorn workers use 1 (one per core)
    detect_width_px: int = 512
    # a JPEG is decoded at the largest of libjpeg's DCT reductions (1/2, 1/4, 1/8) that keeps its
    # longer side at least this long (3280 px -> 1640 px); 0: always at full size
    decode_min_side_px: int = 1600
    warm_markers: bool = True  # re-check the last markers first (fixed camera); else full search
    tile_px: int = 512  # one tile for the default detect width (no overlap computed twice)
    tile_overlap_px: int = 32
    heatmap_threshold: float = 0.5
    max_candidates: int = 40
    min_markers_fit: int = 6
    fit_distortion: bool = True
    min_markers_distortion: int = 8
    # bottom: the camera is turned half a turn, the paths come in at the bottom of the photo
    paths_side: str = "auto"  # photo row the paths reach: auto (read from the tape), top, bottom
    # destination analysis
    destination_threads: int = 2  # destinations analysed in parallel; gunicorn workers use 1
    topview_px_per_mm: float = 2.0
    topview_margin_mm: float = 20.0
    edge_margin_mm: float = 0.0
    marker_exclusion_mm: float = 22.0
    morph_kernel_mm: float = 0.5
    min_area_mm2: float = 600.0
    min_hole_mm2: float = 30.0
    polygon_epsilon_mm: float = 0.3
    drop_tolerance_mm: float = 0.5
    object_radius_mm: float = 20.0
    min_contrast: float = 0.35
    min_confidence: float = 0.7  # a lower confidence is a 422 low_confidence (docs/confidence.md)
    # service
    request_log_size: int = 50
    # "": the log lives in memory, one per process; a path: a SQLite file that all the
    # processes of one server share (gunicorn's config sets one per server run)
    request_log_path: str = ""
    max_query_bytes: int = 2048  # a longer query string is refused (414) before anything runs
    # shared token: when set, every route but /healthz and /openapi.json needs
    # "Authorization: Bearer <token>" (or "X-API-Token: <token>"); never shown or logged
    api_token: str = field(default="", repr=False)
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Refuse a paths_side that is not one of PATHS_SIDES (ValueError naming it)."""
        if self.paths_side not in PATHS_SIDES:
            raise ValueError(
                f"paths_side must be one of {', '.join(PATHS_SIDES)}, not {self.paths_side!r}"
            )

    def replace(self, **changes: Any) -> EdgeConfig:
        """A copy with some fields changed (names checked)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(f"unknown edge config keys: {sorted(unknown)}")
        return dataclasses.replace(self, **{k: _coerce(self, k, v) for k, v in changes.items()})


def _coerce(cfg: EdgeConfig, key: str, value: Any) -> Any:
    """Convert a value (from YAML or an environment string) to the field's type."""
    current = getattr(cfg, key)
    if isinstance(current, tuple):
        if isinstance(value, str):
            value = [v.strip() for v in value.split(",") if v.strip()]
        return tuple(str(v) for v in value)
    if isinstance(current, bool):
        return str(value).lower() in ("1", "true", "yes") if isinstance(value, str) else bool(value)
    if isinstance(current, int) and not isinstance(current, bool):
        return int(value)
    if isinstance(current, float):
        return float(value)
    if isinstance(current, dict):
        return dict(json.loads(value) if isinstance(value, str) else value)
    return str(value)


def load_config(
    path: str | Path | None = None, environ: dict[str, str] | None = None
) -> EdgeConfig:
    """Defaults, then a YAML/JSON file (if given), then EDGE_* environment variables."""
    cfg = EdgeConfig()
    if path:
        data = yaml.safe_load(Path(path).read_text()) or {}
        if not isinstance(data, dict):
            raise ValueError(f"edge config file {path} must hold a mapping, not {type(data)}")
        cfg = cfg.replace(**data)
    env = os.environ if environ is None else environ
    names = {f.name for f in dataclasses.fields(cfg)}
    from_env = {
        k[len(ENV_PREFIX) :].lower(): v
        for k, v in env.items()
        if k.startswith(ENV_PREFIX) and k[len(ENV_PREFIX) :].lower() in names
    }
    return cfg.replace(**from_env) if from_env else cfg
