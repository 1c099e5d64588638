"""The user documentation in docs/ against the code: the configuration tables are generated from
the dataclasses, every HTTP route and error code is described, and the pages link to each other."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import gen_config_docs
import pytest

import edge.errors
from edge.web.openapi import openapi_document

DOCS = Path(__file__).resolve().parents[2] / "docs"
REGENERATE = "run `python tools/gen_config_docs.py` and commit docs/configuration.md"


def test_configuration_tables_are_current() -> None:
    current = (DOCS / "configuration.md").read_text(encoding="utf-8")
    wanted = gen_config_docs.render(current, gen_config_docs.generated_blocks())
    assert wanted == current, f"docs/configuration.md is out of date: {REGENERATE}"


def test_every_robot_and_edge_key_is_in_the_tables() -> None:
    text = (DOCS / "configuration.md").read_text(encoding="utf-8")
    robot = gen_config_docs.sections(gen_config_docs.robot_defaults(), {}, {})
    keys = [row.key for section in robot for row in section.rows]
    assert "control.kp" in keys and "sim.drive.slip" in keys and "arm.geometry.yaw.min_rad" in keys
    missing = [k for k in keys if f"| `{k}` |" not in text]
    assert not missing, f"keys missing from docs/configuration.md: {missing}; {REGENERATE}"
    assert "| `api_token` | `EDGE_API_TOKEN` |" in text


def test_declared_ranges_are_the_ones_the_configuration_checks() -> None:
    defaults = gen_config_docs.robot_defaults()
    load = gen_config_docs.load_robot_value
    assert gen_config_docs.check_ranges(defaults, gen_config_docs.ROBOT_RANGES, load) == []
    # a wrong bound and a forgotten check are both caught
    wrong = dict(gen_config_docs.ROBOT_RANGES)
    wrong["junction.slip_allowance"] = gen_config_docs.Range(0.0, 2.0)
    del wrong["sim.drive.slip"]
    problems = "\n".join(gen_config_docs.check_ranges(defaults, wrong, load))
    assert "junction.slip_allowance: the configuration refuses 1.0, RANGES says [0, 2]" in problems
    assert "sim.drive.slip: the configuration refuses -1.0, RANGES says any value" in problems
    assert "edge_wait.total_s" not in problems


def test_range_text() -> None:
    r = gen_config_docs.Range
    assert r(0.0, 1.0, hi_open=True).shown() == "[0, 1)"
    assert r(0.0, lo_open=True).shown() == "> 0"
    assert r(0.0, 0.05, lo_open=True).accepts(0.05) and not r(0.0, 0.05, lo_open=True).accepts(0.0)


def test_the_token_in_the_environment_never_reaches_the_doc(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("EDGE_API_TOKEN", "s3cret-token")
    blocks = gen_config_docs.generated_blocks()
    assert all("s3cret-token" not in text for text in blocks.values())


def test_the_check_mode_names_the_script(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    stale = tmp_path / "configuration.md"
    text = (DOCS / "configuration.md").read_text(encoding="utf-8")
    stale.write_text(text.replace("| `control.kp` |", "| `control.kp_old` |"), encoding="utf-8")
    assert gen_config_docs.main(["--check", "--path", str(stale)]) == 1
    assert "run python tools/gen_config_docs.py" in capsys.readouterr().out
    assert gen_config_docs.main(["--check", "--path", str(DOCS / "configuration.md")]) == 0


def test_every_route_of_the_openapi_document_is_described() -> None:
    text = (DOCS / "http-api.md").read_text(encoding="utf-8")
    paths = openapi_document()["paths"]
    assert len(paths) >= 7
    shown = {p: p.replace("{request_id}", "<request_id>") for p in paths}
    missing = [
        p for p, q in shown.items() if not re.search(rf"(?<![\w/]){re.escape(q)}(?![\w/])", text)
    ]
    assert not missing, f"routes of /openapi.json missing from docs/http-api.md: {missing}"


def test_every_error_code_is_described() -> None:
    text = (DOCS / "http-api.md").read_text(encoding="utf-8")
    codes = {
        cls.code
        for _, cls in inspect.getmembers(edge.errors, inspect.isclass)
        if issubclass(cls, edge.errors.EdgeError) and cls is not edge.errors.EdgeError
    }
    assert {"bad_parameter", "camera_timeout", "unauthorized"} <= codes
    missing = sorted(c for c in codes if f"`{c}`" not in text)
    assert not missing, f"error codes missing from docs/http-api.md: {missing}"


def test_links_between_the_pages_resolve() -> None:
    pages = sorted(DOCS.glob("*.md"))
    assert {p.name for p in pages} >= {
        "README.md",
        "architecture.md",
        "frames.md",
        "http-api.md",
        "configuration.md",
    }
    broken = []
    for page in pages:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text(encoding="utf-8")):
            if "://" not in target and not (page.parent / target).exists():
                broken.append(f"{page.name} -> {target}")
    assert not broken, f"broken links: {broken}"


def test_the_pages_speak_to_users() -> None:
    for page in DOCS.glob("*.md"):
        text = page.read_text(encoding="utf-8")
        assert "DESIGN.md" not in text, page.name
        assert not re.search(r"(^|[^\w.])/(work)/", text), page.name  # no machine paths
        assert not re.search(r"\bissue #?\d+|(?<![\w/])#\d+\b", text, re.IGNORECASE), page.name
