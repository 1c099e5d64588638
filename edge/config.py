"""One typed configuration of the edge server; every number carries its unit in its name.

Every value, from a file, the environment or code, goes through one strict converter: the wrong
type or a value out of range is a ConfigError naming the key, the value and what is allowed."""

from __future__ import annotations

import dataclasses
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

ENV_PREFIX = "EDGE_"
PATHS_SIDES = ("auto", "top", "bottom")
CHOICES = {"paths_side": PATHS_SIDES}
TRUE_WORDS = frozenset({"true", "yes", "on", "1"})
FALSE_WORDS = frozenset({"false", "no", "off", "0"})
INT_TEXT = re.compile(r"[+-]?[0-9]+")


class ConfigError(ValueError):
    """A configuration value of the wrong type or out of range (the message names the key)."""


@dataclass(frozen=True)
class Bound:
    """The interval a numeric key must lie in; `text` says it in words when a bound depends on
    another key (the numbers then hold with the other keys' defaults, `alone` is what the key's
    own check takes, and the rule between the two is checked by EdgeConfig itself)."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    text: str = ""
    alone: Bound | None = None  # with `text`: what the key's own check takes, whatever the others

    def accepts(self, value: Any) -> bool:
        """True when value is a finite number inside the interval."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        if not math.isfinite(value):
            return False
        if self.lo is not None and (value < self.lo or (self.lo_open and value == self.lo)):
            return False
        return not (
            self.hi is not None and (value > self.hi or (self.hi_open and value == self.hi))
        )

    def accepts_alone(self, value: Any) -> bool:
        """accepts(), leaving out a bound that depends on another key."""
        return (self.alone or self).accepts(value)

    def shown(self) -> str:
        """The interval as the documentation's table prints it ("≥ 1", "(0, 1]")."""
        if self.text:
            return self.text
        if self.hi is None:
            return (
                f"{'>' if self.lo_open else '≥'} {self.lo:g}" if self.lo is not None else "finite"
            )
        if self.lo is None:
            return f"{'<' if self.hi_open else '≤'} {self.hi:g}"
        left, right = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
        return f"{left}{self.lo:g}, {self.hi:g}{right}"

    def needs(self) -> str:
        """The interval as an error message says it (">= 1", "in (0, 1]")."""
        shown = self.shown()
        if shown[0] in "[(":
            return f"in {shown}"
        return shown.replace("≥", ">=").replace("≤", "<=").replace("−", "-")

    def probes(self) -> list[float]:
        """Values just inside and just outside each bound (for the documentation's check)."""
        values: list[float] = []
        for bound in (self.lo, self.hi):
            if bound is not None:
                step = max(abs(bound) * 1e-6, 1e-9)
                values += [bound - step, bound, bound + step]
        return values


POSITIVE = Bound(0.0, lo_open=True)
AT_LEAST_0 = Bound(0.0)
AT_LEAST_1 = Bound(1.0)
FRACTION = Bound(0.0, 1.0)

# the range of every numeric key (a key not listed takes any finite value)
RANGES: dict[str, Bound] = {
    "marker_spacing_mm": POSITIVE,
    "marker_columns": Bound(5.0, text="≥ destinations + 1", alone=Bound(2.0)),
    "marker_radius_mm": POSITIVE,
    "destinations": Bound(1.0, 4.0, text="[1, marker_columns − 1]", alone=AT_LEAST_1),
    "camera_connect_timeout_s": POSITIVE,
    "camera_read_timeout_s": POSITIVE,
    "camera_total_timeout_s": POSITIVE,
    "max_image_bytes": AT_LEAST_1,
    "max_image_pixels": AT_LEAST_1,
    "torch_threads": AT_LEAST_0,
    "opencv_threads": Bound(-1.0),
    "detect_width_px": Bound(64.0),
    "decode_min_side_px": AT_LEAST_0,
    "tile_px": Bound(64.0),
    "tile_overlap_px": Bound(0.0, 511.0, text="[0, tile_px)", alone=AT_LEAST_0),
    "heatmap_threshold": Bound(0.0, 1.0, lo_open=True, hi_open=True),
    "max_candidates": Bound(10.0),
    "min_markers_fit": Bound(4.0),
    "min_markers_distortion": Bound(4.0),
    "destination_threads": AT_LEAST_1,
    "topview_px_per_mm": POSITIVE,
    "topview_margin_mm": AT_LEAST_0,
    "edge_margin_mm": AT_LEAST_0,
    "marker_exclusion_mm": AT_LEAST_0,
    "morph_kernel_mm": AT_LEAST_0,
    "min_area_mm2": AT_LEAST_0,
    "min_hole_mm2": AT_LEAST_0,
    "polygon_epsilon_mm": AT_LEAST_0,
    "drop_tolerance_mm": POSITIVE,
    "object_radius_mm": POSITIVE,
    "min_contrast": FRACTION,
    "min_confidence": FRACTION,
    "request_log_size": AT_LEAST_1,
    "max_query_bytes": AT_LEAST_1,
}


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

    def __post_init__(self) -> None:
        """Refuse a value of the wrong type or outside its range (ConfigError naming it)."""
        for f in dataclasses.fields(self):
            check_value(f.name, getattr(self, f.name), KINDS[f.name])
        if self.destinations > self.marker_columns - 1:
            raise ConfigError(
                f"destinations={self.destinations}: must be at most marker_columns - 1 "
                f"= {self.marker_columns - 1} (a destination lies between two marker columns)"
            )
        if self.tile_overlap_px >= self.tile_px:
            raise ConfigError(
                f"tile_overlap_px={self.tile_overlap_px}: must be below tile_px={self.tile_px}"
            )

    def replace(self, **changes: Any) -> EdgeConfig:
        """A copy with some fields changed: names checked, values converted strictly
        (ConfigError naming the key, the value and what is allowed)."""
        return self.replace_from(changes, "")

    def replace_from(self, changes: dict[str, Any], origin: str) -> EdgeConfig:
        """replace(), with the values' origin (a file, the environment) named in errors."""
        unknown = sorted(set(changes) - set(KINDS))
        if unknown:
            raise ConfigError(
                f"{origin}unknown edge config keys: {unknown} (see docs/configuration.md)"
            )
        converted = {k: convert(k, v, KINDS[k], origin) for k, v in changes.items()}
        return self.checked_replace(converted, origin)

    def checked_replace(self, converted: dict[str, Any], origin: str) -> EdgeConfig:
        """A copy with converted values; a rule between two keys broken names the origin."""
        try:
            return dataclasses.replace(self, **converted)
        except ConfigError as exc:
            raise ConfigError(f"{origin}{exc}") from None


def allowed(key: str, kind: type) -> str:
    """What a key accepts, in words ("an integer >= 1", "true or false")."""
    if kind is bool:
        return "true or false"
    if key in CHOICES:
        return "one of " + ", ".join(CHOICES[key])
    if kind is tuple:
        return "a list of strings (or one comma-separated string)"
    if kind is str:
        return "a string"
    bound = RANGES.get(key)
    noun = "an integer" if kind is int else "a finite number"
    return f"{noun} {bound.needs()}" if bound else noun


def convert(key: str, value: Any, kind: type, origin: str = "") -> Any:
    """value (from YAML, an environment string or code) as the key's type, checked."""
    converted = _converted(value, kind)
    if converted is None:
        raise ConfigError(f"{origin}{key}={value!r}: must be {allowed(key, kind)}")
    check_value(key, converted, kind, origin)
    return converted


def _converted(value: Any, kind: type) -> Any:
    """value as kind, or None if it is not one (no guessing: "ture" is no boolean)."""
    if kind is bool:
        if isinstance(value, bool):
            return value
        word = str(value).strip().lower() if isinstance(value, str | int) else ""
        return True if word in TRUE_WORDS else False if word in FALSE_WORDS else None
    if kind is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        return int(value) if isinstance(value, str) and INT_TEXT.fullmatch(value.strip()) else None
    if kind is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        try:
            return float(value) if isinstance(value, str) else None
        except ValueError:
            return None
    if kind is tuple:
        if isinstance(value, str):
            value = [v.strip() for v in value.split(",") if v.strip()]
        ok = isinstance(value, list | tuple) and all(isinstance(v, str) for v in value)
        return tuple(value) if ok else None
    return value if isinstance(value, str) else None


def check_value(key: str, value: Any, kind: type, origin: str = "") -> None:
    """Refuse a value of the wrong type or outside the key's range (ConfigError)."""
    kinds = (int, float) if kind is float else kind  # an int where a number is wanted
    ok = isinstance(value, kinds) and (kind is bool or not isinstance(value, bool))
    if ok and kind is tuple:
        ok = all(isinstance(v, str) for v in value)
    if ok and kind in (int, float):
        bound = RANGES.get(key)
        ok = math.isfinite(value) and (bound is None or bound.accepts_alone(value))
    if ok and key in CHOICES:
        ok = value in CHOICES[key]
    if not ok:
        raise ConfigError(f"{origin}{key}={value!r}: must be {allowed(key, kind)}")


KINDS: dict[str, type] = {f.name: type(f.default) for f in dataclasses.fields(EdgeConfig)}


def read_config_file(path: str | Path) -> dict[str, Any]:
    """The mapping of a YAML/JSON configuration file; ConfigError (one line) if it is missing,
    unreadable, not YAML or not a mapping."""
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"edge config {path}: cannot be read ({exc.strerror})") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"edge config {path}: not UTF-8 text ({exc.reason})") from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or exc.__class__.__name__
        raise ConfigError(f"edge config {path}: not valid YAML{where}: {problem}") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(
            f"edge config {path}: must hold a mapping of keys, not a {type(data).__name__}"
        )
    return data


def load_config(
    path: str | Path | None = None, environ: dict[str, str] | None = None
) -> EdgeConfig:
    """Defaults, then a YAML/JSON file (if given), then EDGE_* environment variables."""
    cfg = EdgeConfig()
    if path:
        cfg = cfg.replace_from(read_config_file(path), f"edge config {path}: ")
    env = os.environ if environ is None else environ
    from_env = {}
    for name, value in env.items():
        key = name[len(ENV_PREFIX) :].lower()
        if name.startswith(ENV_PREFIX) and key in KINDS:
            from_env[key] = convert(key, value, KINDS[key], f"environment {name}: ")
    return cfg.checked_replace(from_env, "EDGE_* environment: ") if from_env else cfg
