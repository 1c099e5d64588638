"""The VDA 5050 MQTT link against a real Mosquitto: credentials, the retained last will when a
robot dies, schema checks on both sides, and the broker URL forms."""

from __future__ import annotations

import json
import queue
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from agv.vda5050.broker import Broker, BrokerAccess, free_port
from agv.vda5050.link import BrokerUrl, Credentials, Link, LinkError
from agv.vda5050.messages import Headers
from agv.vda5050.schemas import InvalidMessageError
from agv.vda5050.topics import all_robots, topic

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def broker() -> Iterator[BrokerAccess]:
    with Broker(["agv-1"]) as access:
        yield access


def link(access: BrokerAccess, user: str, **kw: Any) -> Link:
    made = Link(BrokerUrl.parse(access.url), Credentials(user, access.passwords[user]), user, **kw)
    made.connect()
    return made


def connection(state: str, serial: str = "agv-1") -> dict[str, Any]:
    return Headers(serial).next("connection") | {"connectionState": state}


def test_wrong_password_and_no_broker_are_named_errors(broker: BrokerAccess) -> None:
    bad = Link(BrokerUrl.parse(broker.url), Credentials("agv-1", "nope"), "agv-1")
    with pytest.raises(LinkError, match="refused agv-1"):
        bad.connect()
    nobody = Link(BrokerUrl("127.0.0.1", free_port(), False), Credentials("agv-1", "x"), "agv-1")
    with pytest.raises(LinkError, match="unreachable"):
        nobody.connect(timeout_s=2)


def test_a_robot_that_dies_leaves_its_retained_last_will(broker: BrokerAccess) -> None:
    script = textwrap.dedent(f"""
        import time
        from agv.vda5050.link import BrokerUrl, Credentials, Link
        from agv.vda5050.messages import Headers
        will = Headers("agv-1").next("connection") | {{"connectionState": "CONNECTIONBROKEN"}}
        key = Credentials("agv-1", {broker.passwords["agv-1"]!r})
        link = Link(BrokerUrl.parse({broker.url!r}), key, "agv-1",
                    will=({topic("agv-1", "connection")!r}, will))
        link.connect()
        online = Headers("agv-1").next("connection") | {{"connectionState": "ONLINE"}}
        link.send({topic("agv-1", "connection")!r}, "connection", online, retain=True)
        print("up", flush=True)
        time.sleep(60)
    """)
    robot = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert robot.stdout is not None and robot.stdout.readline().strip() == "up"
        seen: queue.Queue[str] = queue.Queue()
        master = link(broker, "master")
        master.listen(
            all_robots("connection"), "connection", lambda _t, m: seen.put(m["connectionState"])
        )
        assert seen.get(timeout=5) == "ONLINE"  # retained
        robot.kill()
        assert seen.get(timeout=10) == "CONNECTIONBROKEN"
        master.close()
    finally:
        robot.kill()
        robot.wait()
        assert robot.stdout is not None
        robot.stdout.close()
    late: queue.Queue[str] = queue.Queue()
    newcomer = link(broker, "master")
    newcomer.listen(
        all_robots("connection"), "connection", lambda _t, m: late.put(m["connectionState"])
    )
    assert late.get(timeout=5) == "CONNECTIONBROKEN"  # the will was retained too
    newcomer.close()


def test_invalid_messages_are_not_sent_and_not_delivered(broker: BrokerAccess) -> None:
    robot = link(broker, "agv-1")
    master = link(broker, "master")
    delivered: queue.Queue[dict[str, Any]] = queue.Queue()
    refused: queue.Queue[list[str]] = queue.Queue()
    robot.on_invalid = lambda _t, _k, found: refused.put(found)
    robot.listen(topic("agv-1", "order"), "order", lambda _t, m: delivered.put(m))
    with pytest.raises(InvalidMessageError, match="connectionState"):
        robot.send(topic("agv-1", "connection"), "connection", connection("SLEEPY"))
    master._client.publish(topic("agv-1", "order"), json.dumps({"orderId": "o1"}))
    master._client.publish(topic("agv-1", "order"), b"\xff not json")
    first, second = refused.get(timeout=5), refused.get(timeout=5)
    assert any("headerId" in p for p in first) and "not JSON" in second[0]
    assert delivered.empty()
    robot.close()
    master.close()


@pytest.mark.parametrize(
    ("url", "expected"),
    [
        ("mqtt://127.0.0.1:1884", BrokerUrl("127.0.0.1", 1884, False)),
        ("mqtt://broker.local", BrokerUrl("broker.local", 1883, False)),
        ("mqtts://broker.local", BrokerUrl("broker.local", 8883, True)),
    ],
)
def test_broker_urls(url: str, expected: BrokerUrl) -> None:
    assert BrokerUrl.parse(url) == expected


@pytest.mark.parametrize(
    "url", ["http://x:1883", "mqtt://", "mqtt://h:99999", "mqtt://u:p@h", "mqtt://h/path", "h:1883"]
)
def test_bad_broker_urls_are_refused_by_name(url: str) -> None:
    with pytest.raises(ValueError, match="broker URL"):
        BrokerUrl.parse(url)


def test_credentials_from_a_file_or_the_environment(tmp_path: Path, monkeypatch: Any) -> None:
    secret = tmp_path / "pw"
    secret.write_text("s3cret\n")
    assert Credentials.load("agv-1", str(secret)) == Credentials("agv-1", "s3cret")
    monkeypatch.setenv("AGV_MQTT_PASSWORD", "from-env")
    assert Credentials.load("agv-1") == Credentials("agv-1", "from-env")
    with pytest.raises(ValueError, match="credentials file"):
        Credentials.load("agv-1", str(tmp_path / "missing"))
