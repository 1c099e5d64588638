"""Configuration (file, environment), `python -m edge` and `python -m edge.train`."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import cv2
import pytest
import requests

from edge.__main__ import main as edge_main
from edge.config import EdgeConfig, load_config
from edge.serve.service import EdgeService
from edge.train.trainer import evaluate, parse_args, train
from edge.vision.model import load_model


def test_config_file_then_environment(tmp_path: Path) -> None:
    path = tmp_path / "edge.yaml"
    path.write_text(
        "camera_url: http://cam:8000\ncamera_allow_list: [cam:8000, cam2]\nobject_radius_mm: 30\n"
    )
    cfg = load_config(
        path, environ={"EDGE_OBJECT_RADIUS_MM": "35.5", "EDGE_TORCH_THREADS": "1", "OTHER": "x"}
    )
    assert cfg.camera_url == "http://cam:8000"
    assert cfg.camera_allow_list == ("cam:8000", "cam2")
    assert cfg.object_radius_mm == 35.5
    assert cfg.torch_threads == 1


def test_opencv_threads_apply_to_the_process_and_minus_one_leaves_them() -> None:
    before = cv2.getNumThreads()
    try:
        EdgeService(EdgeConfig(opencv_threads=1, torch_threads=0), model=load_model())
        assert cv2.getNumThreads() == 1
        cv2.setNumThreads(3)
        EdgeService(EdgeConfig(torch_threads=0), model=load_model())  # default -1: untouched
        assert cv2.getNumThreads() == 3
    finally:
        cv2.setNumThreads(before)


def test_config_rejects_unknown_keys(tmp_path: Path) -> None:
    path = tmp_path / "edge.yaml"
    path.write_text("camera_urll: http://x\n")
    with pytest.raises(ValueError, match="camera_urll"):
        load_config(path, environ={})
    with pytest.raises(ValueError, match="nope"):
        EdgeConfig().replace(nope=1)


def test_cli_reports_missing_weights_and_exits_2(tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("EDGE_CONFIG", "placeholder")  # main() sets it; monkeypatch restores it
    path = tmp_path / "edge.yaml"
    path.write_text(f"weights_path: {tmp_path / 'missing.pt'}\n")
    assert edge_main(["--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert "cannot start" in err and "missing.pt" in err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_python_m_edge_serves_healthz() -> None:
    port = _free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "edge", "--port", str(port), "--camera", "http://127.0.0.1:9"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                r = requests.get(f"http://127.0.0.1:{port}/healthz", timeout=1)
                break
            except requests.ConnectionError:
                assert time.monotonic() < deadline, "python -m edge did not start"
                time.sleep(0.2)
        assert r.status_code == 200
        assert r.json()["camera_url"] == "http://127.0.0.1:9"
        bad = requests.get(f"http://127.0.0.1:{port}/v1/delivery", timeout=10)
        assert bad.status_code == 502 and bad.json()["error"]["code"] == "camera_unreachable"
    finally:
        proc.terminate()
        proc.wait(10)


def test_training_command_writes_loadable_weights_and_metrics(tmp_path: Path) -> None:
    out = tmp_path / "w.pt"
    args = parse_args(
        [
            "--out",
            str(out),
            "--train",
            "8",
            "--test",
            "4",
            "--procedural",
            "8",
            "--epochs",
            "1",
            "--batch",
            "8",
            "--threads",
            "1",
        ]
    )
    metrics = train(args)
    assert out.is_file() and out.stat().st_size < 5_000_000
    model = load_model(out)
    assert {"master_test_iou", "master_test_markers_found", "drawn_test_iou"} <= set(metrics)
    assert 0.0 <= metrics["master_test_iou"] <= 1.0
    assert all(v >= 0.0 for v in metrics.values())  # no -1.0 standing in for "none found"
    assert model.stride == 8


def test_shipped_metrics_meet_the_bar() -> None:
    shipped = json.loads((Path(__file__).parents[2] / "edge" / "unet_markers.json").read_text())
    # the test samples carry the training's photometric range, markers down to 2.8 px in radius
    # and covered ones labelled whole (edge.train.data), so the IoU bar is lower than on clean
    # large markers
    assert shipped["master_test_iou"] > 0.55 and shipped["drawn_test_iou"] > 0.65
    assert shipped["master_test_marker_recall"] > 0.8 and shipped["drawn_test_marker_recall"] > 0.8
    assert 0 <= shipped["master_test_centre_error_px_mean"] < 2.0


def test_evaluate_counts_a_perfect_prediction() -> None:
    import torch

    class Oracle(torch.nn.Module):
        def __init__(self, y: torch.Tensor) -> None:
            super().__init__()
            self.y = y

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return (self.y[: len(x)] * 2 - 1) * 20

    y = torch.zeros(1, 1, 64, 64)
    y[0, 0, 20:30, 30:40] = 1
    m = evaluate(Oracle(y), torch.zeros(1, 3, 64, 64), y)  # type: ignore[arg-type]
    assert m["test_iou"] == 1.0 and m["test_marker_recall"] == 1.0
    assert m["test_centre_error_px_mean"] == 0.0


def test_training_stops_at_its_time_budget(tmp_path: Path) -> None:
    args = parse_args(
        [
            "--out",
            str(tmp_path / "w.pt"),
            "--train",
            "8",
            "--test",
            "2",
            "--procedural",
            "8",
            "--epochs",
            "500",
            "--batch",
            "4",
            "--threads",
            "1",
            "--max-minutes",
            "0",
        ]
    )
    started = time.monotonic()
    metrics = train(args)
    assert time.monotonic() - started < 20  # 500 epochs would take minutes
    assert (tmp_path / "w.pt").is_file() and "master_test_iou" in metrics
