"""Each machine's extra holds what its program imports: the robot loop on the JETANK (fake buses,
the GStreamer camera on videotestsrc) and the camera server run in a fresh interpreter whose
import system refuses torch, Flask and the other machines' packages; what they did import must
come from their own extra's distributions (read from the installed package's metadata)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import pytest
from packaging.requirements import Requirement

REPO = Path(__file__).resolve().parents[2]
PROJECT = "agv-edge"
OWN_PACKAGES = {"agv", "arm", "edge"}
# not from an extra: setuptools' hook that `python -m venv` installs, and the editable install's
# finder of the project itself
BESIDE_EXTRAS = ("_distutils_hack", "_editable_")

# Runs first in the child: a meta-path finder that refuses the blocked top-level names (and
# agv._core when listed) and records every attempt, even one a library catches.
BLOCKER = """
import importlib.abc, json, sys
BLOCKED = set(json.loads(sys.argv[1]))
ATTEMPTS = []
class Refuse(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name in BLOCKED or name.split(".")[0] in BLOCKED:
            ATTEMPTS.append(name)
            raise ModuleNotFoundError(f"{name} is blocked in this test", name=name)
        return None
sys.meta_path.insert(0, Refuse())
def where(module):
    path = getattr(module, "__file__", None) or list(getattr(module, "__path__", []) or [None])[0]
    return str(path) if path else None
def report(**extra):
    top = {m.split(".")[0] for m in sys.modules} - set(sys.stdlib_module_names) - {"__main__"}
    loaded = {m: where(sys.modules[m]) for m in sorted(top) if m in sys.modules}
    print("REPORT " + json.dumps({"attempts": ATTEMPTS, "loaded": loaded, **extra}))
"""

ROBOT = """
import os, sys
import serial, smbus2
real_exists = os.path.exists  # the buses' device files, as on the JETANK
os.path.exists = lambda path: str(path) in ("/dev/i2c-1", "/dev/ttyTHS1") or real_exists(path)
from agv.hardware.jetank import camera
from agv.hardware.jetank.fake_i2c import FakeI2CBus
from arm.fake_serial import FakeSerialPort
smbus2.SMBus = lambda bus: FakeI2CBus()
serial.Serial = lambda *args, **kwargs: FakeSerialPort()
camera.gstreamer_pipeline = lambda config: (
    "videotestsrc is-live=true ! video/x-raw,width=300,height=300,framerate=30/1 ! "
    "videoconvert ! video/x-raw,format=BGR ! appsink name=sink max-buffers=1 drop=true sync=false"
)
from agv.__main__ import main
code = main(["--robot", "jetank", "--edge", "http://127.0.0.1:9", "--jobs", "1",
             "--out", sys.argv[2], "--set", "edge_wait.total_s=0", "--set", "edge.attempts=1"])
report(code=code)
"""

CAMERA = """
import sys, urllib.request
import agv, agv.camera.__main__
from agv.camera import make_backend, serve_in_background
with serve_in_background(make_backend("file", image=sys.argv[2])) as server:
    with urllib.request.urlopen(server.url + "/capture?width=320", timeout=10) as capture:
        photo = [capture.status, capture.headers["Content-Type"], len(capture.read())]
    with urllib.request.urlopen(server.url + "/healthz", timeout=10) as health:
        healthy = health.status
report(capture=photo, health=healthy, version=agv.__version__)
"""


def requirements_of(extras: set[str]) -> set[str]:
    """The distributions (normalised names) the project's extras pull in, transitively."""
    wanted: set[str] = set()
    seen: set[tuple[str, frozenset[str]]] = set()
    todo = [(PROJECT, frozenset(extras))]
    while todo:
        name, chosen = item = todo.pop()
        if item in seen:
            continue
        seen.add(item)
        for text in distribution(name).requires or []:
            requirement = Requirement(text)
            marker = requirement.marker
            environments = [{"extra": extra} for extra in chosen or {""}]
            if marker is not None and not any(marker.evaluate(env) for env in environments):
                continue
            dependency = normalise(requirement.name)
            if dependency != PROJECT:
                wanted.add(dependency)
            todo.append((dependency, frozenset(requirement.extras)))
    return wanted


def normalise(name: str) -> str:
    """A distribution name as PEP 503 compares them."""
    return re.sub(r"[-_.]+", "-", name).lower()


def foreign_modules(loaded: dict[str, str | None], allowed: set[str]) -> list[str]:
    """Top-level modules loaded from files that no allowed distribution installed (the project's
    own packages, the interpreter's and file-less stubs such as PyGObject's `gtk` aside)."""
    files = {
        Path(str(d.locate_file(f))).resolve()
        for name in allowed
        for d in [distribution(name)]
        for f in d.files or []
    }
    folders = {folder for f in files for folder in f.parents}  # namespace packages too
    foreign = []
    for module, path in loaded.items():
        if module in OWN_PACKAGES or module.startswith(BESIDE_EXTRAS) or path is None:
            continue
        where = Path(path).resolve()
        if where.is_relative_to(Path(sys.base_prefix).resolve()):
            continue
        if where not in files and where not in folders:
            foreign.append(module)
    return foreign


def run_child(script: str, blocked: set[str], argument: str) -> tuple[dict, str]:
    """Run BLOCKER + script in a fresh interpreter; its REPORT line and its whole output."""
    done = subprocess.run(
        [sys.executable, "-c", BLOCKER + script, json.dumps(sorted(blocked)), argument],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )
    lines = [line for line in done.stdout.splitlines() if line.startswith("REPORT ")]
    assert lines, f"child failed (exit {done.returncode}):\n{done.stdout}\n{done.stderr}"
    return json.loads(lines[-1][len("REPORT ") :]), done.stdout


@pytest.mark.slow  # about 10 s: a whole (failing) job on the fake robot
def test_the_robot_loop_on_the_jetank_imports_only_its_extra(tmp_path: Path) -> None:
    blocked = {"torch", "flask", "werkzeug", "gunicorn", "tqdm", "polylabel"}
    result, output = run_child(ROBOT, blocked, str(tmp_path / "report"))
    assert result["attempts"] == []
    assert not {"torch", "flask", "werkzeug"} & set(result["loaded"])
    assert {"cv2", "numpy", "ruckig", "gi", "serial", "smbus2"} <= set(result["loaded"])
    assert foreign_modules(result["loaded"], requirements_of({"robot", "gst"})) == []
    # it ran: the camera line, then the job that failed on the unreachable edge server
    assert "camera: nvarguscamerasrc sensor-id=0 at 30 fps, 300x300, read by PyGObject" in output
    assert result["code"] == 1 and "http://127.0.0.1:9/v1/delivery unreachable" in output
    assert (tmp_path / "report" / "report.json").is_file()


def test_the_camera_server_needs_neither_torch_nor_flask_nor_the_cxx_core(tmp_path: Path) -> None:
    image = tmp_path / "frame.jpg"
    image.write_bytes((REPO / "docs" / "images" / "remote_preview.jpg").read_bytes())
    blocked = {"torch", "agv._core", "shapely", "ruckig", "yaml", "requests", "matplotlib"}
    blocked |= {"smbus2", "serial", "gi", "tqdm", "gunicorn", "jsonschema", "paho"}
    blocked |= {"flask", "werkzeug", "jinja2", "itsdangerous", "click", "blinker"}
    result, _ = run_child(CAMERA, blocked, str(image))
    assert result["capture"][:2] == [200, "image/jpeg"] and result["capture"][2] > 1000
    assert result["health"] == 200
    assert result["attempts"] == ["agv._core"]  # agv's version then comes from the metadata
    assert result["version"] == distribution(PROJECT).version
    assert foreign_modules(result["loaded"], requirements_of({"camera"})) == []
    assert not {"torch", "flask", "werkzeug"} & set(result["loaded"])
    others = {
        m for m in result["loaded"] if m not in OWN_PACKAGES and not m.startswith(BESIDE_EXTRAS)
    }
    assert others == {"cv2", "numpy"}


def test_no_machine_but_the_edge_server_installs_torch() -> None:
    robot, camera = requirements_of({"robot", "gst"}), requirements_of({"camera"})
    assert not {"torch", "flask", "werkzeug", "gunicorn"} & robot
    assert camera == {"numpy", "opencv-python-headless"}  # http.server serves the photos
    assert {"torch", "flask", "shapely", "gunicorn"} <= requirements_of({"edge"})


def test_every_extra_names_installed_distributions() -> None:
    for extra in ("robot", "gst", "camera", "edge", "sim", "test"):
        for name in requirements_of({extra}):
            try:
                distribution(name)
            except PackageNotFoundError:
                pytest.fail(f"extra {extra} needs {name}, which is not installed here")


def test_the_robot_side_parses_as_its_lowest_python() -> None:
    """requires-python's floor is the lowest Python of the robot side (JetPack 4.6 gets it from
    uv); ruff and mypy target the same one, and every robot-side file parses in its grammar."""
    import ast
    import tomllib

    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text())
    floor = pyproject["project"]["requires-python"]
    assert floor == ">=3.11"
    assert pyproject["tool"]["ruff"]["target-version"] == "py311"
    assert pyproject["tool"]["mypy"]["python_version"] == "3.11"
    files = sorted((REPO / "python" / "agv").rglob("*.py")) + sorted((REPO / "arm").rglob("*.py"))
    assert len(files) > 50
    for path in files:
        ast.parse(path.read_text(), filename=str(path), feature_version=(3, 11))
