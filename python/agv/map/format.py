"""The YAML map of the cell (docs/frames.md): loading, validation, the shipped maps."""

from __future__ import annotations

from pathlib import Path

import yaml

from agv.map.checks import MapChecker
from agv.map.model import CellMap, Edge, MapError, MapProblem, round_corners
from agv.map.yaml_places import load_with_lines

MAPS_DIR = Path(__file__).resolve().parent / "maps"

__all__ = [
    "CellMap",
    "Edge",
    "MapError",
    "MapProblem",
    "default_map_path",
    "load_map",
    "parse_map",
    "round_corners",
    "loop_map_path",
    "second_map_path",
]


def default_map_path() -> Path:
    """Path of the shipped default map."""
    return MAPS_DIR / "default.yaml"


def second_map_path() -> Path:
    """Path of the shipped second map (other branch order and distances)."""
    return MAPS_DIR / "reversed.yaml"


def loop_map_path() -> Path:
    """Path of the shipped fleet map: a one-way loop with destination and parking spurs."""
    return MAPS_DIR / "loop.yaml"


def load_map(path: str | Path) -> CellMap:
    """Load and validate a map file; raise MapError listing every problem with its place."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise MapError(source, [MapProblem("<file>", None, f"cannot read it: {reason}")]) from exc
    return parse_map(text, source)


def parse_map(text: str, source: str = "<string>") -> CellMap:
    """Parse and validate map YAML text; raise MapError listing every problem with its place."""
    try:
        data, lines = load_with_lines(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        raise MapError(source, [MapProblem("<yaml>", line, f"not valid YAML: {exc}")]) from exc
    checker = MapChecker(lines)
    cell = checker.build(data, source)
    if checker.problems or cell is None:
        raise MapError(source, checker.problems)
    return cell
