"""The dashboard in headless Chromium during a real sim run (`python -m agv --dashboard`).

One run serves every test of this file, in order: the page waits for Start, then the camera
updates and the state changes; Pause holds the robot and Resume (its own button) resumes it;
a Pause pressed as the arm begins to place holds the arm with the object; the results table
fills as each job finishes; a slider tunes the PID and Save writes the --config file; "Lay drop
area" makes the human lay one; Stop stops the robot (wheels zero, state says stopped, pose
frozen); the finished run says so and refuses every command (409); the run exits with code 1
and its terminal holds no access line per poll.
"""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml
from playwright.sync_api import Browser, Page, sync_playwright

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
STARTUP_TIMEOUT_S = 90.0
WAIT_MS = 20_000
LINGER_S = 6.0


@dataclass
class LiveRun:
    """The `python -m agv --dashboard` subprocess, its page address and its output."""

    process: subprocess.Popen[str]
    url: str
    config_path: Path
    lines: list[str] = field(default_factory=list)
    reader: threading.Thread | None = None

    def output(self) -> str:
        """Everything the run printed so far."""
        return "".join(self.lines)


def _start_run(tmp: Path) -> LiveRun:
    config_path = tmp / "agv.yaml"
    config_path.write_text("control:\n  kp: 1.0\n  kd: 1.0\nrun:\n  seed: 3\n")
    command = [
        sys.executable, "-m", "agv", "--jobs", "2", "--out", str(tmp / "report"),
        "--config", str(config_path), "--dashboard", "--dashboard-port", "0",
        "--dashboard-speed", "3", "--dashboard-linger", str(LINGER_S),
    ]  # fmt: skip
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1
    )
    assert process.stdout is not None
    lines: list[str] = []
    url = ""
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    for line in process.stdout:
        lines.append(line)
        found = re.search(r"dashboard at (http://127\.0\.0\.1:\d+/)", line)
        if found:
            url = found.group(1)
            break
        if time.monotonic() > deadline:
            break
    if not url:
        process.kill()
        process.communicate()
        raise AssertionError(f"no dashboard address printed:\n{''.join(lines)}")
    run = LiveRun(process, url, config_path, lines)
    stdout = process.stdout
    run.reader = threading.Thread(target=lambda: lines.extend(stdout), daemon=True)
    run.reader.start()
    return run


@pytest.fixture(scope="module")
def live_run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveRun]:
    run = _start_run(tmp_path_factory.mktemp("dashboard-run"))
    try:
        yield run
    finally:
        if run.process.poll() is None:
            run.process.terminate()
            run.process.wait(timeout=10)
        if run.reader is not None:
            run.reader.join(timeout=5)
        assert run.process.stdout is not None
        run.process.stdout.close()


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(
            executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS
        )
        yield chromium
        chromium.close()


@dataclass
class Dashboard:
    """The page and what its console said."""

    page: Page
    errors: list[str]

    def state(self) -> dict[str, Any]:
        """/api/state as the page's own origin serves it."""
        answer = self.page.request.get(self.page.url.rstrip("/") + "/api/state")
        assert answer.ok
        data: dict[str, Any] = answer.json()
        return data

    def wait_for(self, what: str, condition: Callable[[dict[str, Any]], bool]) -> dict[str, Any]:
        """Poll /api/state until condition holds (AssertionError naming `what` after 20 s)."""
        deadline = time.monotonic() + WAIT_MS / 1000
        while time.monotonic() < deadline:
            state = self.state()
            if condition(state):
                return state
            self.page.wait_for_timeout(50)
        raise AssertionError(f"timed out waiting for {what}; last state: {state}")

    def text(self, selector: str) -> str:
        """The text of one element."""
        return self.page.locator(selector).inner_text()


@pytest.fixture(scope="module")
def dashboard(live_run: LiveRun, browser: Browser) -> Iterator[Dashboard]:
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(live_run.url)
    yield Dashboard(page, errors)
    page.close()


def _pose(state: dict[str, Any]) -> tuple[float, float, float]:
    p = state["pose"]
    return (p["x_mm"], p["y_mm"], p["heading_rad"])


def test_the_run_waits_for_start(dashboard: Dashboard) -> None:
    page = dashboard.page
    page.wait_for_selector("body[data-run-state='waiting']", timeout=WAIT_MS)
    assert dashboard.text("#run-state").lower() == "waiting"
    assert "waiting for Start" in dashboard.text("#state-reason")
    state = dashboard.state()
    assert state["sim_time_s"] == 0.0 and state["frame_seq"] == 0
    assert page.locator("#btn-pause").is_disabled()
    assert page.locator("#btn-resume").is_hidden()
    assert dashboard.text("#results-count") == "(none finished yet)"


def test_start_runs_the_robot_and_the_camera_updates(dashboard: Dashboard) -> None:
    page = dashboard.page
    page.click("#btn-start")
    page.wait_for_selector("body[data-run-state='running']", timeout=WAIT_MS)
    assert page.locator("#btn-start").is_hidden() and page.locator("#btn-resume").is_disabled()
    page.wait_for_function(
        "Number(document.getElementById('camera').dataset.seq || 0) >= 3", timeout=WAIT_MS
    )
    first = page.request.get(page.url + "frame.jpg")
    page.wait_for_function(
        f"Number(document.getElementById('camera').dataset.seq) > "
        f"{int(first.headers['x-frame-seq']) + 2}",
        timeout=WAIT_MS,
    )
    second = page.request.get(page.url + "frame.jpg")
    assert first.body()[:2] == b"\xff\xd8" and first.body() != second.body()
    assert page.evaluate("document.getElementById('camera').naturalWidth") == 300
    page.wait_for_selector("body[data-mission-state='follow_line']", timeout=WAIT_MS)
    events = dashboard.text("#events")
    for state in ("pick: at the source", "request_delivery: object held", "follow_line: route"):
        assert state in events
    moving = dashboard.wait_for("the wheels to turn", lambda s: s["wheels"]["left"] > 0.1)
    assert moving["job"]["number"] == 1 and moving["job"]["destination"] in (1, 2, 3, 4)


def test_pause_holds_the_robot_and_resume_resumes(dashboard: Dashboard) -> None:
    page = dashboard.page
    page.click("#btn-pause")
    page.wait_for_selector("body[data-run-state='paused']", timeout=WAIT_MS)
    held = dashboard.wait_for("the loop to hold", lambda s: s["holding"])
    assert held["wheels"] == {"left": 0, "right": 0}
    page.wait_for_selector("#run-state[data-state='paused']", timeout=WAIT_MS)
    assert page.locator("#btn-pause").is_disabled() and page.locator("#btn-resume").is_enabled()
    for _ in range(6):  # a pause holds: nothing moves on the sim clock for a while
        page.wait_for_timeout(100)
        now = dashboard.state()
        assert now["sim_time_s"] == held["sim_time_s"] and _pose(now) == _pose(held)
        assert now["wheels"] == {"left": 0, "right": 0}
    page.click("#btn-resume")
    dashboard.wait_for("sim time to run on", lambda s: s["sim_time_s"] > held["sim_time_s"] + 0.5)
    assert dashboard.state()["run_state"] == "running"


# in the page: poll the state and press Pause the moment the mission enters `place`
PAUSE_AT_PLACE_JS = """async (timeoutMs) => {
  const end = Date.now() + timeoutMs;
  while (Date.now() < end) {
    const st = await (await fetch("/api/state")).json();
    if (st.mission_state === "place") { document.getElementById("btn-pause").click(); return st; }
    await new Promise((r) => setTimeout(r, 15));
  }
  return null;
}"""


def test_pause_while_placing_holds_the_arm_and_the_object(dashboard: Dashboard) -> None:
    """Before: the arm's place ran outside the held drive loop, so a Pause pressed as it
    began let the object down (5 s later) while the page said PAUSED; the hold came after."""
    page = dashboard.page
    pressed = page.evaluate(PAUSE_AT_PLACE_JS, WAIT_MS * 2)
    assert pressed is not None, "the mission never entered place"
    held = dashboard.wait_for("the arm to hold", lambda s: s["holding"])
    assert held["mission_state"] == "place", held["events"][-3:]  # held in the middle of it
    assert held["wheels"] == {"left": 0, "right": 0}
    page.wait_for_selector("#run-state[data-state='paused']", timeout=WAIT_MS)
    for _ in range(6):  # it stays held there: the place does not go on, the job does not end
        page.wait_for_timeout(100)
        now = dashboard.state()
        assert now["holding"] and now["mission_state"] == "place" and now["jobs"] == []
        assert now["events"][-1] == held["events"][-1]
    page.click("#btn-resume")
    dashboard.wait_for("the place to end", lambda s: s["mission_state"] != "place")


def test_the_results_table_fills_as_each_job_finishes(dashboard: Dashboard) -> None:
    page = dashboard.page
    page.wait_for_selector("#results tbody tr[data-job='1']", timeout=WAIT_MS * 2)
    truth = dashboard.wait_for(  # the robot's row first, then the simulation's report of it
        "job 1's placement error", lambda s: s["jobs"][0]["placement_error_mm"] is not None
    )
    (row,) = truth["jobs"]
    page.wait_for_function(
        "document.querySelector(\"#results tbody tr[data-job='1'] td:nth-child(4)\")"
        f".textContent === '{row['placement_error_mm']:.1f}'",
        timeout=WAIT_MS,
    )
    assert row["number"] == 1 and row["delivered"] is True and row["outcome"] == "delivered"
    assert row["destination"] in (1, 2, 3, 4) and len(row["drop_point_mm"]) == 2
    assert 0.0 <= row["placement_error_mm"] < 10.0  # the simulation's truth, from the report
    assert 20.0 < row["job_time_s"] < 120.0
    cells = page.locator("#results tbody tr[data-job='1'] td").all_inner_texts()
    assert cells[0] == "1" and cells[1] == str(row["destination"])
    assert cells[3] == f"{row['placement_error_mm']:.1f}" and cells[5] == "delivered"
    assert dashboard.text("#results-count") == "(1 of 1 delivered)"
    api = page.request.get(page.url.rstrip("/") + "/api/jobs").json()
    assert api == {"jobs": [row], "finished": False}
    dashboard.wait_for("job 2", lambda s: s["job"].get("number") == 2)  # job 1's row stays
    assert len(dashboard.state()["jobs"]) == 1


def test_tuning_slider_applies_and_saves_to_the_config(
    dashboard: Dashboard, live_run: LiveRun
) -> None:
    page = dashboard.page
    slider = page.locator("#tuning input[name='kd']")
    slider.evaluate("(el) => { el.value = '0.75'; el.dispatchEvent(new Event('change')); }")
    tuned = dashboard.wait_for("kd 0.75", lambda s: s["tuning"]["kd"] == 0.75)
    assert tuned["tuning"]["kp"] == 1.0
    page.click("#btn-save")
    page.wait_for_selector("#save-result:has-text('saved to')", timeout=WAIT_MS)
    saved = yaml.safe_load(live_run.config_path.read_text())
    assert saved["control"]["kd"] == 0.75 and saved["control"]["cruise_speed_mm_s"] == 150.0
    assert saved["run"] == {"seed": 3}


def test_lay_drop_area_makes_the_human_lay_one(dashboard: Dashboard) -> None:
    page = dashboard.page
    page.click("#btn-lay-area")
    page.wait_for_selector("#events li.note", timeout=WAIT_MS)
    note = page.locator("#events li.note").first.inner_text()
    assert re.search(r"laid a drop area in destination [1-4]", note), note


def test_stop_stops_the_robot(dashboard: Dashboard, live_run: LiveRun) -> None:
    page = dashboard.page
    page.wait_for_function("document.getElementById('remote').naturalWidth > 0", timeout=WAIT_MS)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "dashboard-running.png"))
    dashboard.wait_for("the wheels to turn", lambda s: s["wheels"]["left"] != 0)
    page.click("#btn-stop")
    # stopped, and at once finished: the stopped job was the run's last
    stopped_or_over = "body[data-run-state='stopped'], body[data-run-state='finished']"
    page.wait_for_selector(stopped_or_over, timeout=WAIT_MS)
    stopped = dashboard.wait_for("the mission to abort", lambda s: s["mission_state"] == "aborted")
    assert "stopped by the operator" in stopped["state_reason"]
    assert stopped["wheels"] == {"left": 0, "right": 0}
    page.wait_for_selector("body[data-mission-state='aborted']", timeout=WAIT_MS)
    assert "stopped by the operator" in dashboard.text("#state-reason")
    for _ in range(6):  # the robot stands: the pose and the clock stay where the stop left them
        page.wait_for_timeout(100)
        now = dashboard.state()
        assert _pose(now) == _pose(stopped) and now["sim_time_s"] == stopped["sim_time_s"]
    page.wait_for_selector("#finished:not([hidden])", timeout=WAIT_MS)
    page.screenshot(path=str(ARTIFACTS / "dashboard-stopped.png"))


def test_the_finished_run_says_so_and_refuses_every_command(dashboard: Dashboard) -> None:
    """Before: after the run the badge said RUNNING, Pause and Stop stayed enabled and their
    POSTs answered 200 doing nothing."""
    page = dashboard.page
    page.wait_for_selector("body[data-run-state='finished']", timeout=WAIT_MS)
    assert dashboard.text("#run-state").lower() == "finished"
    assert page.locator("#run-state").get_attribute("data-outcome") == "failed"
    banner = dashboard.text("#finished")
    assert banner.startswith("Run finished: delivered 1/2 jobs, stopped by the operator"), banner
    for button in ("#btn-pause", "#btn-resume", "#btn-stop", "#btn-lay-area", "#btn-start"):
        assert page.locator(button).is_disabled(), button
    for action in ("pause", "resume", "stop", "start", "lay_area"):
        answer = page.request.post(page.url + "api/control", data={"action": action})
        assert answer.status == 409 and answer.headers["content-type"] == "application/json"
        assert answer.json()["error"]["code"] == "run_finished", action
    rows = dashboard.state()["jobs"]
    assert [r["delivered"] for r in rows] == [True, False]
    assert rows[1]["outcome"] == "failed: stopped by the operator (dashboard)"
    failed_cells = page.locator("#results tbody tr.failed td").all_inner_texts()
    assert failed_cells[0] == "2" and "stopped by the operator" in failed_cells[5]
    page.screenshot(path=str(ARTIFACTS / "dashboard-finished.png"), full_page=True)
    assert dashboard.errors == []


def test_the_run_exits_1_and_its_terminal_has_no_access_lines(live_run: LiveRun) -> None:
    """Before: werkzeug wrote a line per poll into the terminal between the job lines."""
    assert live_run.process.wait(timeout=LINGER_S + 30) == 1
    assert live_run.reader is not None
    live_run.reader.join(timeout=5)
    out = live_run.output()
    delivered = re.search(r"delivered (\d)/(\d)", out)
    assert "stopped by the operator" in out and delivered, out
    assert int(delivered.group(1)) < int(delivered.group(2))
    assert "GET /" not in out and "POST /" not in out and "HTTP/1.1" not in out, out
