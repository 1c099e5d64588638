"""The numbered examples in examples/python run as a user runs them (a subprocess with this
interpreter), exit 0 and print numbers that are right: each test parses a key number and checks
it, against the truth the example prints or against the library called here."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import cv2
import pytest

from agv.map import default_map_path, load_map, plan_route
from arm.kinematics import ArmKinematics

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "python"
NUMBER = r"([-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?)"


def run_example(name: str, *args: str, cwd: Path, timeout_s: float = 60.0) -> str:
    """Run one example; its stdout, after asserting it exited 0."""
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )
    assert done.returncode == 0, f"{name} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    return done.stdout


def numbers(pattern: str, text: str) -> list[float]:
    """Every number captured by pattern ({n} stands for a number), in order."""
    matches = list(re.finditer(pattern.replace("{n}", NUMBER), text))
    assert matches, f"{pattern!r} not in:\n{text}"
    return [float(v) for m in matches for v in m.groups()]


def test_every_example_has_a_test() -> None:
    names = sorted(p.name for p in EXAMPLES.glob("*.py"))
    assert names == [
        "01_line_pipeline.py",
        "02_arm_kinematics.py",
        "03_simulated_cell.py",
        "04_edge_request.py",
        "05_one_delivery.py",
    ]


def test_01_line_pipeline_finds_the_true_centre(tmp_path: Path) -> None:
    out = run_example("01_line_pipeline.py", cwd=tmp_path)
    errors_px = numbers(r"centroid error {n} px", out)
    assert len(errors_px) == 2 and max(errors_px) <= 2.0
    assert "straight: path_found True, junction none" in out
    assert "t_junction: path_found True, junction t_junction" in out


def test_02_arm_kinematics_round_trip_and_miss(tmp_path: Path) -> None:
    out = run_example("02_arm_kinematics.py", cwd=tmp_path)
    (round_trip_mm,) = numbers(r"IK round trip error {n} mm", out)
    assert round_trip_mm < 0.1
    (miss_mm,) = numbers(r"\nmiss {n} mm", out)
    assert miss_mm == pytest.approx(ArmKinematics().miss_mm((600.0, 0.0, 20.0)), abs=0.05)
    assert miss_mm > 250.0  # 600 mm is far beyond the 90 + 160 mm links
    duration_s, samples, dt_s, peak_rad_s = numbers(
        r"trajectory stow -> drop pose: {n} s, {n} samples at {n} s, peak {n} rad/s", out
    )[:4]
    assert samples == math.ceil(duration_s / dt_s - 1e-9) + 1
    assert 0.0 < peak_rad_s <= 1.5 + 1e-9  # the default velocity limit


def test_03_simulated_cell_plans_and_writes_frames(tmp_path: Path) -> None:
    out = run_example("03_simulated_cell.py", str(tmp_path / "out"), cwd=tmp_path)
    route = plan_route(load_map(default_map_path()), 3)
    steps = ", ".join(f"{s.junction} {s.action.value}" for s in route.outbound.steps)
    assert f"route to destination 3 (terminal {route.terminal}): {steps}" in out
    onboard = cv2.imread(str(tmp_path / "out" / "onboard.png"))
    remote = cv2.imread(str(tmp_path / "out" / "remote.jpg"))
    assert onboard is not None and onboard.shape == (300, 300, 3)
    assert remote is not None and remote.shape == (616, 820, 3)
    assert onboard.std() > 10.0 and remote.std() > 10.0  # a scene, not a blank image


@pytest.mark.slow
def test_04_edge_request_is_within_3_mm_of_truth(tmp_path: Path) -> None:
    out = run_example("04_edge_request.py", cwd=tmp_path, timeout_s=120.0)
    x_mm, y_mm, true_x_mm, true_y_mm = numbers(
        r"drop point \({n}, {n}\) mm, truth \({n}, {n}\) mm", out
    )[:4]
    (error_mm,) = numbers(r"drop point error {n} mm", out)
    assert error_mm == pytest.approx(math.hypot(x_mm - true_x_mm, y_mm - true_y_mm), abs=0.15)
    assert error_mm < 3.0
    assert "destination 2," in out  # the lowest destination holding an area


@pytest.mark.slow
def test_05_one_delivery_places_within_10_mm(tmp_path: Path) -> None:
    out = run_example("05_one_delivery.py", str(tmp_path), cwd=tmp_path, timeout_s=180.0)
    assert re.search(r"job 1: destination \d, delivered\n", out), out
    x_mm, y_mm, true_x_mm, true_y_mm = numbers(
        r"edge drop point \({n}, {n}\) mm, truth \({n}, {n}\) mm", out
    )[:4]
    assert math.hypot(x_mm - true_x_mm, y_mm - true_y_mm) < 3.0
    (placement_error_mm,) = numbers(r"\nplacement error {n} mm", out)
    assert placement_error_mm <= 10.0
    assert (tmp_path / "edge-server.log").is_file()
