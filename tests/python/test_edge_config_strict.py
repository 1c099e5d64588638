"""The edge configuration's one strict converter: a value of the wrong type or out of range, from
a file, the environment or code, is a one-line error naming the key, the value and what is
allowed; `python -m edge` then exits 2 before anything starts. And the command lines' help."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

import pytest
import torch
from edge_fixtures import shared_model

from edge import create_app
from edge.__main__ import main as edge_main
from edge.__main__ import parse_args as edge_parse_args
from edge.config import KINDS, RANGES, ConfigError, EdgeConfig, load_config
from edge.train.trainer import default_out, evaluate
from edge.train.trainer import parse_args as train_parse_args
from edge.vision.model import WEIGHTS_PATH


@pytest.mark.parametrize(
    ("line", "named"),
    [
        ("camera_total_timeout_s: -5", "camera_total_timeout_s=-5.0: must be a finite number > 0"),
        (
            "camera_connect_timeout_s: 0",
            "camera_connect_timeout_s=0.0: must be a finite number > 0",
        ),
        ("max_image_bytes: -1", "max_image_bytes=-1: must be an integer >= 1"),
        ("max_image_bytes: lots", "max_image_bytes='lots': must be an integer >= 1"),
        ("max_image_bytes: 2.5", "max_image_bytes=2.5: must be an integer >= 1"),
        ("fit_distortion: ture", "fit_distortion='ture': must be true or false"),
        ("warm_markers: 2", "warm_markers=2: must be true or false"),
        ("paths_side: left", "paths_side='left': must be one of auto, top, bottom"),
        ("heatmap_threshold: .nan", "heatmap_threshold=nan: must be a finite number in (0, 1)"),
        ("min_confidence: 1.5", "min_confidence=1.5: must be a finite number in [0, 1]"),
        ("api_token: 1234", "api_token=1234: must be a string"),
        ("destinations: 5", "destinations=5: must be at most marker_columns - 1 = 4"),
        ("camera_allow_list: [[a]]", "camera_allow_list=[['a']]: must be a list of strings"),
    ],
)
def test_a_bad_value_in_the_file_names_file_key_value_and_rule(
    tmp_path: Path, line: str, named: str
) -> None:
    path = tmp_path / "edge.yaml"
    path.write_text(line + "\n")
    with pytest.raises(ConfigError) as caught:
        load_config(path, environ={})
    message = str(caught.value)
    assert named in message and str(path) in message and "\n" not in message, message


@pytest.mark.parametrize(
    ("name", "value", "named"),
    [
        (
            "EDGE_TORCH_THREADS",
            "two",
            "EDGE_TORCH_THREADS: torch_threads='two': must be an integer",
        ),
        ("EDGE_FIT_DISTORTION", "ture", "fit_distortion='ture': must be true or false"),
        ("EDGE_MAX_IMAGE_BYTES", "-1", "max_image_bytes=-1: must be an integer >= 1"),
        ("EDGE_CAMERA_READ_TIMEOUT_S", "inf", "camera_read_timeout_s=inf: must be a finite"),
    ],
)
def test_a_bad_environment_value_names_the_variable(name: str, value: str, named: str) -> None:
    with pytest.raises(ConfigError, match="^environment ") as caught:
        load_config(None, environ={name: value})
    assert named in str(caught.value)


@pytest.mark.parametrize(
    ("raw", "wanted"), [("false", False), ("No", False), ("0", False), ("TRUE", True), ("on", True)]
)
def test_booleans_take_the_usual_words_only(raw: str, wanted: bool) -> None:
    assert load_config(None, environ={"EDGE_FIT_DISTORTION": raw}).fit_distortion is wanted


def test_two_environment_keys_that_depend_on_each_other_are_applied_together() -> None:
    cfg = load_config(None, environ={"EDGE_DESTINATIONS": "5", "EDGE_MARKER_COLUMNS": "6"})
    assert (cfg.destinations, cfg.marker_columns) == (5, 6)
    with pytest.raises(ConfigError, match="destinations=5: must be at most marker_columns - 1"):
        load_config(None, environ={"EDGE_DESTINATIONS": "5"})


def test_a_smaller_layout_is_accepted_whole() -> None:
    cfg = EdgeConfig(marker_columns=4, destinations=3, marker_spacing_mm=260)
    assert (cfg.marker_columns, cfg.destinations) == (4, 3)
    with pytest.raises(ConfigError, match="destinations=4: must be at most marker_columns - 1"):
        EdgeConfig(marker_columns=4)


def test_code_gets_the_same_checks_as_files() -> None:
    with pytest.raises(ConfigError, match="max_image_bytes=0"):
        EdgeConfig(max_image_bytes=0)
    with pytest.raises(ConfigError, match="tile_overlap_px=512: must be below tile_px=512"):
        EdgeConfig(tile_overlap_px=512)
    with pytest.raises(ConfigError, match="camera_total_timeout_s=-5"):
        EdgeConfig().replace(camera_total_timeout_s=-5)
    assert EdgeConfig().replace(camera_total_timeout_s="3.5").camera_total_timeout_s == 3.5


def test_every_declared_range_is_the_one_enforced() -> None:
    """Each bound of RANGES, probed just inside and just outside, is accepted or refused as
    declared (the documentation's table is generated from the same table)."""
    for key, bound in RANGES.items():
        assert KINDS[key] in (int, float), key
        for probe in [-1.0, 0.0, 1.0, 1e6, *bound.probes()]:
            value = int(probe) if KINDS[key] is int else probe
            if KINDS[key] is int and value != probe:
                continue
            try:
                EdgeConfig().replace(**{key: value})
                accepted = True
            except ConfigError:
                accepted = False
            assert accepted == bound.accepts(value), (key, value, bound.shown())


def test_the_unused_extra_field_is_gone() -> None:
    assert "extra" not in {f.name for f in dataclasses.fields(EdgeConfig)}
    with pytest.raises(ConfigError, match="unknown edge config keys"):
        EdgeConfig().replace(extra={})


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("camera_url: [\n", "not valid YAML at line 2"),
        ("- a list\n", "must hold a mapping of keys, not a list"),
        ("max_image_bytes: lots\n", "max_image_bytes='lots'"),
        ("camera_allow_list: ['cam 1:80']\n", "camera_allow_list[0]='cam 1:80'"),
        ("camera_url: ftp://cam\n", "camera_url"),
        ("camera_total_timeout_s: -5\n", "camera_total_timeout_s=-5.0"),
    ],
)
def test_python_m_edge_exits_2_with_one_line(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture,
    text: str,
    named: str,
) -> None:
    monkeypatch.setenv("EDGE_CONFIG", "placeholder")  # main() sets it; monkeypatch restores it
    path = tmp_path / "edge.yaml"
    path.write_text(text)
    assert edge_main(["--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and named in err and "Traceback" not in err, err


def test_a_missing_config_file_names_the_flag(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.delenv("EDGE_CONFIG", raising=False)
    assert edge_main(["--config", str(tmp_path / "missing.yaml")]) == 2
    err = capsys.readouterr().err
    assert "--config" in err and "missing.yaml: no such file" in err and "EDGE_CONFIG" not in err


def test_a_bad_environment_value_stops_python_m_edge(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.delenv("EDGE_CONFIG", raising=False)
    monkeypatch.setenv("EDGE_TORCH_THREADS", "two")
    assert edge_main([]) == 2
    assert "EDGE_TORCH_THREADS: torch_threads='two'" in capsys.readouterr().err


def test_create_app_refuses_a_bad_override() -> None:
    with pytest.raises(ConfigError, match="max_image_bytes=-1"):
        create_app({"model": shared_model(), "max_image_bytes": -1})


def test_python_m_edge_help_lists_the_environment_and_explains_host_and_port(
    capsys: pytest.CaptureFixture,
) -> None:
    with pytest.raises(SystemExit) as done:
        edge_parse_args(["--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    for name in ("EDGE_CAMERA_ALLOW_LIST", "EDGE_CONFIG", "EDGE_API_TOKEN", "EDGE_<KEY>"):
        assert name in text
    assert "address to listen on (default: 127.0.0.1" in text
    assert "port to listen on (default: 8080)" in text


def test_training_writes_a_new_run_folder_not_the_shipped_model() -> None:
    args = train_parse_args([])
    assert Path(args.out) != WEIGHTS_PATH and Path(args.out).resolve() != WEIGHTS_PATH.resolve()
    when = datetime(2026, 5, 4, 3, 2, 1, tzinfo=UTC)
    assert default_out(when) == Path("out/edge-train/20260504-030201/unet_markers.pt")
    assert train_parse_args(["--out", "w.pt"]).out == "w.pt"


def test_training_help_shows_the_defaults(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        train_parse_args(["--help"])
    text = " ".join(capsys.readouterr().out.split()).replace("- ", "-")
    assert "(default: 8)" in text and "(default: 0.003)" in text and "(default: 1024)" in text
    assert "out/edge-train/TIME/unet_markers.pt" in text and "(default: None)" not in text


def test_metrics_of_a_model_that_finds_nothing_have_no_stand_in_values() -> None:
    class Blind(torch.nn.Module):
        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return torch.full_like(x, -20.0)

    y = torch.zeros(2, 1, 64, 64)
    y[:, 0, 20:30, 30:40] = 1
    m = evaluate(Blind(), torch.zeros(2, 1, 64, 64), y)  # type: ignore[arg-type]
    assert m["test_marker_recall"] == 0.0 and m["test_markers_found"] == 0.0
    assert "test_centre_error_px_mean" not in m and -1.0 not in m.values()


@pytest.mark.parametrize(
    ("name", "value", "named"),
    [
        ("EDGE_MAX_IMAGE_BYTES", "lots", "max_image_bytes='lots': must be an integer >= 1"),
        ("EDGE_WORKERS", "two", "EDGE_WORKERS='two': must be an integer >= 1"),
        ("EDGE_CONFIG", "missing.yaml", "EDGE_CONFIG='missing.yaml': no such file"),
    ],
)
def test_gunicorn_stops_in_one_line_before_any_worker(
    tmp_path: Path, name: str, value: str, named: str
) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("EDGE_")}
    done = subprocess.run(
        [str(Path(sys.executable).parent / "gunicorn"), "-c", "python:edge.serve.gunicorn_conf",
         "edge:create_app()"],
        env={**env, name: value, "EDGE_BIND": "127.0.0.1:0"},
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().count("\n") == 0 and named in done.stderr, done.stderr
