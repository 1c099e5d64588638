"""Map loading (good and broken files) and route planning on both shipped maps."""

import math
from pathlib import Path

import pytest

from agv.map import (
    Action,
    MapError,
    RouteError,
    default_map_path,
    load_map,
    parse_map,
    plan_route,
    second_map_path,
)

GOOD = default_map_path().read_text()


def test_default_map_layout_matches_the_design():
    cell = load_map(default_map_path())
    assert cell.tape_width_mm == 20.0
    assert cell.markers_mm().tolist()[0] == [0.0, 0.0]
    assert cell.markers_mm().tolist()[9] == [1120.0, 280.0]
    assert sorted(cell.destinations) == [1, 2, 3, 4]
    assert cell.junctions() == ["J1", "J2", "J3"]
    for k, name in cell.destinations.items():
        x, y = cell.nodes[name]
        assert 280 * (k - 1) < x < 280 * k and -80 <= y < 0
    assert all(e.points_mm[:, 1].max() < 0 for e in cell.edges)
    x, y, heading = cell.source_pose()
    assert (x, y, heading) == (-420.0, -400.0, 0.0)


@pytest.mark.parametrize(
    ("k", "actions", "back"),
    [
        (1, ["right"], ["left"]),
        (2, ["straight", "right"], ["left", "straight"]),
        (3, ["straight", "straight", "right"], ["left", "straight", "straight"]),
        (4, ["straight", "straight", "straight"], ["straight", "straight", "straight"]),
    ],
)
def test_default_map_routes(k, actions, back):
    route = plan_route(load_map(default_map_path()), k)
    assert [s.action.value for s in route.outbound.steps] == actions
    assert [s.action.value for s in route.back.steps] == back
    assert route.outbound.end == f"T{k}" and route.back.end == "S"
    assert math.isclose(route.outbound.end_heading_rad, math.pi / 2, abs_tol=1e-9)
    assert route.outbound.length_mm == pytest.approx(route.back.length_mm)


def test_second_map_has_other_order_and_left_turns():
    cell = load_map(second_map_path())
    first = [plan_route(cell, k).outbound.steps[0].junction for k in (1, 2, 3, 4)]
    assert first == ["J4"] * 4
    route = plan_route(cell, 4)
    assert [s.action for s in route.outbound.steps] == [Action.LEFT]
    assert [s.action for s in route.back.steps] == [Action.RIGHT]
    assert route.outbound.steps[0].distance_mm == pytest.approx(580.0)
    assert [s.action for s in plan_route(cell, 2).outbound.steps] == [
        Action.STRAIGHT,
        Action.STRAIGHT,
        Action.LEFT,
    ]


def test_route_step_lists_the_branches_seen_on_arrival():
    step = plan_route(load_map(default_map_path()), 1).back.steps[0]
    assert step.junction == "J1" and step.branches == (Action.LEFT, Action.RIGHT)


def test_unknown_destination_is_a_route_error():
    with pytest.raises(RouteError, match="destination 7"):
        plan_route(load_map(default_map_path()), 7)


def problems_of(text: str) -> list[str]:
    with pytest.raises(MapError) as info:
        parse_map(text, "broken.yaml")
    return [str(p) for p in info.value.problems]


def test_unknown_node_names_its_line_and_key_path():
    text = GOOD.replace("- {points: [J1, T1]}", "- {points: [J1, T9]}")
    (msg,) = problems_of(text)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if "T9" in t)
    assert msg.startswith(f"line {line}, paths[4].points[1]") and "unknown node 'T9'" in msg


def test_several_problems_are_all_reported():
    text = GOOD.replace("tape_width_mm: 20", "tape_width_mm: -3").replace(
        "J2: [420, -400]", "J2: [420, 15]"
    )
    msgs = problems_of(text)
    assert any("tape_width_mm" in m and "-3" in m for m in msgs)
    assert any("nodes.J2" in m and "y_mm=15" in m for m in msgs)


def test_missing_key_and_unknown_key():
    msgs = problems_of(GOOD.replace("source: S\n", "sourse: S\n"))
    assert any("missing required key 'source'" in m for m in msgs)
    assert any("unknown key 'sourse'" in m for m in msgs)


def test_close_junctions_and_skewed_branch_are_rejected():
    msgs = problems_of(GOOD.replace("J2: [420, -400]", "J2: [300, -400]"))
    assert any("'J1' and 'J2' are 160 mm apart" in m for m in msgs)
    msgs = problems_of(GOOD.replace("T2: [420, -20]", "T2: [520, -20]"))
    assert any("junction 'J2' has a branch at" in m for m in msgs)


def test_terminal_away_from_its_square_is_rejected():
    text = GOOD.replace("T4: [980, -20]", "T4: [980, -200]").replace(
        "[J3, [980, -400], T4]", "[J3, [980, -400], T4]"
    )
    assert any("not at the near edge of square 4" in m for m in problems_of(text))


def test_yaml_syntax_error_has_a_line(tmp_path: Path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nnodes: [1, 2\n")
    with pytest.raises(MapError) as info:
        load_map(bad)
    assert info.value.problems[0].line is not None and "not valid YAML" in str(info.value)


def test_missing_file_is_a_map_error(tmp_path: Path):
    with pytest.raises(MapError, match="cannot read"):
        load_map(tmp_path / "nope.yaml")


def test_corner_radius_too_large_is_rejected():
    text = GOOD.replace("corner_radius_mm: 150", "corner_radius_mm: 600")
    assert any("corner radius 600" in m for m in problems_of(text))


GAP_PATH = "- {points: [S, J1]}"


def with_gaps(gaps: str) -> str:
    assert GAP_PATH in GOOD
    return GOOD.replace(GAP_PATH, "- {points: [S, J1], gaps_mm: " + gaps + "}")


def test_tape_gaps_are_parsed_sorted_and_left_out_of_the_rendered_tape():
    import numpy as np

    from agv.sim.floor import cell_floor, map_bounds_mm
    from agv.sim.world import SimWorld

    cell = parse_map(with_gaps("[[250, 250], [100, 40]]"))
    edge = next(e for e in cell.edges if (e.a, e.b) == ("S", "J1"))
    assert edge.gaps_mm == ((100.0, 40.0), (250.0, 250.0))
    assert edge.length_mm == pytest.approx(560.0)  # the route still runs through the gaps
    floor = cell_floor(cell, map_bounds_mm(cell), 2.0, seed=0)
    intact = cell_floor(parse_map(GOOD), map_bounds_mm(cell), 2.0, seed=0)

    def grey(tex, x_mm: float, y_mm: float) -> float:
        ((c, r),) = tex.to_px(np.array([[x_mm, y_mm]])).astype(int)
        return float(tex.image_bgr[r, c].mean())

    # S is at x = -420: the gaps are x in [-320, -280] and [-170, 80]
    for x_mm in (-300.0, -100.0, 0.0):
        assert grey(floor, x_mm, -400.0) > 100.0 > grey(intact, x_mm, -400.0)  # wood, not tape
    for x_mm in (-400.0, -330.0, -270.0, -200.0):
        assert grey(floor, x_mm, -400.0) < 60.0  # tape on either side of the gaps
    # and the onboard camera sees the gap: the view 80 mm before the long gap has less tape
    world_gap, world_ok = SimWorld(cell, seed=1), SimWorld(parse_map(GOOD), seed=1)
    for w in (world_gap, world_ok):
        w.set_pose(-250.0, -400.0, 0.0)
    dark_gap = (world_gap.render_onboard().mean(axis=2) < 60).mean()
    dark_ok = (world_ok.render_onboard().mean(axis=2) < 60).mean()
    assert dark_gap < dark_ok - 0.01


@pytest.mark.parametrize(
    ("gaps", "expected"),
    [
        ("[[10, 40]]", "gap [10, 40] must have a length > 0 and lie within [50, 510] mm"),
        ("[[300, 400]]", "gap [300, 400] must have a length > 0"),
        ("[[200, 0]]", "gap [200, 0] must have a length > 0"),
        ("[[100, 100], [150, 40]]", "gaps starting at 100 and 150 mm overlap"),
        ("[[100, x]]", "expected a number, got 'x'"),
        ("[100, 40]", "expected [start_mm, length_mm], got 100"),
        ("7", "expected a list of [start_mm, length_mm], got 7"),
    ],
)
def test_bad_tape_gaps_are_rejected_with_their_place(gaps: str, expected: str):
    (msg,) = problems_of(with_gaps(gaps))
    line = next(i for i, t in enumerate(with_gaps(gaps).splitlines(), 1) if "gaps_mm" in t)
    assert msg.startswith(f"line {line}, paths[0].gaps_mm"), msg
    assert expected in msg, msg
