"""The cell layout has one source, the map: what the started edge server is given, and how an
edge server's reported layout is compared with the map's."""

from __future__ import annotations

from agv.map import default_map_path, load_map, parse_map
from agv.wiring.layout import layout_differences, layout_environment, map_layout


def test_the_maps_layout_in_the_edge_servers_keys_and_variables() -> None:
    text = default_map_path().read_text()
    cell = parse_map(text.replace("marker_spacing_mm: 280", "marker_spacing_mm: 262.125"))
    layout = map_layout(cell)
    assert layout == {
        "marker_spacing_mm": 262.125,
        "marker_columns": 5,
        "marker_radius_mm": 15.0,
        "destinations": 4,
    }
    assert layout_environment(layout) == {
        "EDGE_MARKER_SPACING_MM": "262.125",  # exact, not rounded to 6 digits
        "EDGE_MARKER_COLUMNS": "5",
        "EDGE_MARKER_RADIUS_MM": "15.0",
        "EDGE_DESTINATIONS": "4",
    }


def test_only_the_keys_that_differ_are_named_with_both_values() -> None:
    wanted = map_layout(load_map(default_map_path()))
    served = dict(wanted, marker_spacing_mm=260.0, destinations="4")
    assert layout_differences(wanted, served) == [
        "marker_spacing_mm: map 280, edge server 260.0",
        "destinations: map 4, edge server '4'",
    ]
    assert layout_differences(wanted, dict(wanted)) == []
    missing = {k: v for k, v in wanted.items() if k != "marker_radius_mm"}
    assert layout_differences(wanted, missing) == ["marker_radius_mm: map 15, edge server None"]
