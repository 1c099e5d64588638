"""The cell's Mosquitto: no anonymous clients, a password per client, and an ACL under which a
robot publishes only its own reports and reads only its own commands (real broker, real MQTT)."""

from __future__ import annotations

import contextlib
import json
import queue
import time
from collections.abc import Iterator

import paho.mqtt.client as mqtt
import pytest

from agv.vda5050.broker import Broker, BrokerAccess
from agv.vda5050.broker_acl import acl_text
from agv.vda5050.topics import TopicError, all_robots, topic

QUIET_S = 0.6  # how long we wait to be sure a message does not arrive


class Peer:
    """One MQTT client and the messages it received."""

    def __init__(self, access: BrokerAccess, user: str | None, password: str | None) -> None:
        self.inbox: queue.Queue[tuple[str, bytes]] = queue.Queue()
        self.connected: queue.Queue[int] = queue.Queue()
        self.client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=f"t-{user}")
        if user is not None:
            self.client.username_pw_set(user, password)
        self.client.on_message = lambda _c, _u, m: self.inbox.put((m.topic, m.payload))
        self.client.on_connect = lambda _c, _u, _f, rc, _p: self.connected.put(rc.value)
        self.client.connect(access.host, access.port)
        self.client.loop_start()
        self.reason = self.connected.get(timeout=5)

    def subscribe(self, filt: str) -> None:
        done: queue.Queue[int] = queue.Queue()
        self.client.on_subscribe = lambda *_a: done.put(1)
        self.client.subscribe(filt, qos=1)
        done.get(timeout=5)

    def publish(self, where: str, payload: dict[str, object]) -> None:
        self.client.publish(where, json.dumps(payload), qos=1).wait_for_publish(timeout=5)

    def received(self, timeout_s: float = QUIET_S) -> list[str]:
        got, deadline = [], time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with contextlib.suppress(queue.Empty):
                got.append(self.inbox.get(timeout=0.05)[0])
        return got

    def close(self) -> None:
        self.client.loop_stop()
        self.client.disconnect()


@pytest.fixture(scope="module")
def broker() -> Iterator[BrokerAccess]:
    with Broker(["agv-1", "agv-2"]) as access:
        yield access


@pytest.fixture
def peers(broker: BrokerAccess) -> Iterator[dict[str, Peer]]:
    made = {
        name: Peer(broker, name, broker.passwords[name]) for name in ("agv-1", "agv-2", "master")
    }
    yield made
    for p in made.values():
        p.close()


def test_anonymous_and_wrong_password_are_refused(broker: BrokerAccess) -> None:
    anonymous = Peer(broker, None, None)
    wrong = Peer(broker, "agv-1", "not-the-password")
    try:
        assert anonymous.reason != 0 and wrong.reason != 0
    finally:
        anonymous.close()
        wrong.close()


def test_each_client_has_its_own_password(broker: BrokerAccess) -> None:
    assert len(set(broker.passwords.values())) == 3
    swapped = Peer(broker, "agv-1", broker.passwords["agv-2"])
    try:
        assert swapped.reason != 0
    finally:
        swapped.close()


def test_a_robot_publishes_its_own_state_but_not_another_robots(peers: dict[str, Peer]) -> None:
    peers["master"].subscribe(all_robots("state"))
    peers["agv-2"].publish(topic("agv-1", "state"), {"forged": True})
    peers["agv-2"].publish(topic("agv-2", "state"), {"own": True})
    peers["agv-1"].publish(topic("agv-1", "state"), {"own": True})
    got = peers["master"].received()
    assert sorted(got) == [topic("agv-1", "state"), topic("agv-2", "state")]


def test_a_robot_reads_its_own_orders_only(peers: dict[str, Peer]) -> None:
    peers["agv-1"].subscribe(topic("agv-1", "order"))
    peers["agv-2"].subscribe(topic("agv-1", "order"))  # the broker must deliver nothing
    peers["agv-2"].subscribe(topic("agv-2", "order"))
    peers["master"].publish(topic("agv-1", "order"), {"orderId": "o1"})
    peers["master"].publish(topic("agv-2", "order"), {"orderId": "o2"})
    assert peers["agv-1"].received() == [topic("agv-1", "order")]
    assert peers["agv-2"].received() == [topic("agv-2", "order")]


def test_a_robot_cannot_send_orders_and_the_master_cannot_forge_state(
    peers: dict[str, Peer],
) -> None:
    peers["agv-2"].subscribe(topic("agv-2", "order"))
    peers["master"].subscribe(all_robots("state"))
    peers["agv-1"].publish(topic("agv-2", "order"), {"orderId": "forged"})
    peers["master"].publish(topic("agv-1", "state"), {"forged": True})
    assert peers["agv-2"].received() == []
    assert peers["master"].received() == []


def test_acl_text_names_only_the_robot_own_topics() -> None:
    text = acl_text(["agv-1"], ["master"])
    robot_block = text.split("\n\n")[0].splitlines()
    assert robot_block[0] == "user agv-1"
    assert all("/agv-1/" in line for line in robot_block[1:])
    assert sum(line.startswith("topic write") for line in robot_block) == 4
    assert sum(line.startswith("topic read") for line in robot_block) == 2


@pytest.mark.parametrize("serial", ["agv/1", "agv+", "#", "$SYS", ""])
def test_topic_levels_refuse_what_mqtt_or_vda5050_forbid(serial: str) -> None:
    with pytest.raises(TopicError, match="serial number"):
        topic(serial, "state")
    with pytest.raises(TopicError):
        Broker([serial])
