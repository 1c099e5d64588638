"""Each robot's newest agvPosition from its `visualization` messages (10 Hz), so the dashboard's
footprints move between the robot's `state` messages (on events and once a second)."""

from __future__ import annotations

import threading
from datetime import datetime
from typing import Any

from agv.vda5050.link import Link
from agv.vda5050.topics import all_robots


class LivePoses:
    """The newest visualization position per robot, kept under a lock (MQTT threads write)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._latest: dict[str, dict[str, Any]] = {}

    def listen(self, link: Link) -> None:
        """Follow every robot's visualization topic on the link."""
        link.listen(all_robots("visualization"), "visualization", lambda _t, m: self.take(m))

    def take(self, message: dict[str, Any]) -> None:
        """Keep a visualization message's position (one without agvPosition is ignored)."""
        if "agvPosition" not in message:
            return
        entry = {"timestamp": message["timestamp"], "agvPosition": dict(message["agvPosition"])}
        with self._lock:
            self._latest[message["serialNumber"]] = entry

    def latest(self) -> dict[str, dict[str, Any]]:
        """serial -> {timestamp, agvPosition}, a copy."""
        with self._lock:
            return {s: dict(e) for s, e in self._latest.items()}


def newer(a: str, b: str) -> bool:
    """Whether VDA 5050 timestamp a is later than b (False when either cannot be read)."""
    try:
        return datetime.fromisoformat(a) > datetime.fromisoformat(b)
    except ValueError:
        return False
