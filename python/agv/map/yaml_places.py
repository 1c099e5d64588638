"""Load YAML keeping the line of every key, so map errors can name their place."""

from __future__ import annotations

from typing import Any

import yaml

Place = tuple[Any, ...]


def load_with_lines(text: str) -> tuple[Any, dict[Place, int]]:
    """Return the plain YAML value and a map from key path (tuple) to its 1-based line."""
    node = yaml.compose(text, Loader=yaml.SafeLoader)
    lines: dict[Place, int] = {}
    if node is None:
        return None, lines
    return _convert(node, (), lines), lines


def _convert(node: yaml.Node, place: Place, lines: dict[Place, int]) -> Any:
    """Return the Python value of a composed node, recording lines under place."""
    lines[place] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            key = yaml.SafeLoader(" ").construct_object(key_node)
            out[key] = _convert(value_node, (*place, key), lines)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_convert(v, (*place, i), lines) for i, v in enumerate(node.value)]
    return yaml.SafeLoader(" ").construct_object(node)


def place_text(place: Place) -> str:
    """Return a key path as text, e.g. paths[3].points[1]."""
    text = ""
    for part in place:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text or "<top>"
