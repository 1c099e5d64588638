"""One MQTT connection speaking VDA 5050: the broker URL and credentials, the last will, the
QoS and retain flag of each topic, and every message checked against its schema before it is
sent and after it is received."""

from __future__ import annotations

import json
import os
import queue
import ssl
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import paho.mqtt.client as mqtt

from agv.vda5050.schemas import problems, validate
from agv.vda5050.topics import QOS

DEFAULT_PORTS = {"mqtt": 1883, "mqtts": 8883}
CONNECT_TIMEOUT_S = 10.0


class LinkError(RuntimeError):
    """The broker could not be reached, or refused us."""


@dataclass(frozen=True)
class BrokerUrl:
    """Where a broker listens: `mqtt://host:port` or `mqtts://host:port` (TLS)."""

    host: str
    port: int
    tls: bool

    @classmethod
    def parse(cls, url: str) -> BrokerUrl:
        """Parse a broker URL, refusing anything but mqtt:// and mqtts:// with a host."""
        parts = urlsplit(url)
        if parts.scheme not in DEFAULT_PORTS or not parts.hostname:
            raise ValueError(
                f"broker URL {url!r}: expected mqtt://HOST[:PORT] or mqtts://HOST[:PORT]"
            )
        if parts.path not in ("", "/") or parts.query or parts.username:
            raise ValueError(
                f"broker URL {url!r}: no path, query or credentials (see --broker-credentials)"
            )
        try:
            port = parts.port or DEFAULT_PORTS[parts.scheme]
        except ValueError as err:
            raise ValueError(f"broker URL {url!r}: {err}") from None
        return cls(parts.hostname, port, parts.scheme == "mqtts")


@dataclass(frozen=True)
class Credentials:
    """A username and password for the broker."""

    username: str
    password: str = ""

    @classmethod
    def load(
        cls, username: str, path: str | None = None, env: str = "AGV_MQTT_PASSWORD"
    ) -> Credentials:
        """The password from a file (first line) or from the environment; none if neither."""
        if path:
            try:
                return cls(username, Path(path).read_text(encoding="utf-8").splitlines()[0].strip())
            except (OSError, IndexError) as err:
                raise ValueError(f"broker credentials file {path}: {err or 'empty'}") from None
        return cls(username, os.environ.get(env, ""))


Handler = Callable[[str, dict[str, Any]], None]


class Link:
    """A connected MQTT client; `send` checks and publishes, `listen` delivers checked messages.

    Messages that fail their schema on arrival go to `on_invalid` (the AGV reports them as a
    validationError) instead of the handler."""

    def __init__(
        self,
        url: BrokerUrl,
        credentials: Credentials,
        client_id: str,
        will: tuple[str, dict[str, Any]] | None = None,
    ) -> None:
        self.url, self.client_id = url, client_id
        self._client = mqtt.Client(
            mqtt.CallbackAPIVersion.VERSION2, client_id=client_id, protocol=mqtt.MQTTv311
        )
        self._client.username_pw_set(credentials.username, credentials.password or None)
        if url.tls:
            self._client.tls_set(cert_reqs=ssl.CERT_REQUIRED)
        if will is not None:
            topic, message = will
            validate("connection", message)
            self._client.will_set(topic, json.dumps(message), qos=QOS["connection"], retain=True)
        self._handlers: dict[str, tuple[str, Handler]] = {}
        self.on_invalid: Callable[[str, str, list[str]], None] = lambda *_a: None
        self._connected: queue.Queue[int] = queue.Queue()
        self._subscribed: dict[int, threading.Event] = {}  # message id -> the broker's SUBACK
        self._lock = threading.Lock()
        self._client.on_connect = self._on_connect
        self._client.on_message = self._on_message
        self._client.on_subscribe = self._on_subscribe

    def connect(self, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
        """Connect and wait for the broker's answer; LinkError names the reason."""
        try:
            self._client.connect(self.url.host, self.url.port, keepalive=10)
        except OSError as err:
            raise LinkError(f"broker {self.url.host}:{self.url.port} unreachable: {err}") from None
        self._client.loop_start()
        try:
            code = self._connected.get(timeout=timeout_s)
        except queue.Empty:
            self.close()
            raise LinkError(
                f"broker {self.url.host}:{self.url.port}: no answer in {timeout_s} s"
            ) from None
        if code != 0:
            self.close()
            raise LinkError(f"broker refused {self.client_id}: {mqtt.connack_string(code)}")

    def _on_connect(self, _c: Any, _u: Any, _flags: Any, reason: Any, _p: Any) -> None:
        code = reason.value if hasattr(reason, "value") else int(reason)
        self._connected.put(code)
        if code == 0:
            with self._lock:
                for topic_name, (kind, _h) in self._handlers.items():
                    self._client.subscribe(topic_name, qos=QOS[kind])

    def listen(
        self, topic_name: str, kind: str, handler: Handler, timeout_s: float = CONNECT_TIMEOUT_S
    ) -> None:
        """Deliver every valid message of this kind arriving on the topic to the handler; returns
        once the broker has confirmed the subscription (LinkError if it does not in time), so
        that nothing sent from then on is missed."""
        with self._lock:
            self._handlers[topic_name] = (kind, handler)
        # not under the lock: the SUBACK may come (and set its event) before mid is known here
        result, mid = self._client.subscribe(topic_name, qos=QOS[kind])
        if result == mqtt.MQTT_ERR_NO_CONN:
            return  # not connected yet: the connection subscribes to every handler's topic
        if result != mqtt.MQTT_ERR_SUCCESS or mid is None:
            raise LinkError(f"cannot subscribe to {topic_name}: {mqtt.error_string(result)}")
        with self._lock:
            confirmed = self._subscribed.setdefault(mid, threading.Event())
        if not confirmed.wait(timeout_s):
            raise LinkError(f"broker did not confirm the subscription to {topic_name}")
        with self._lock:
            self._subscribed.pop(mid, None)

    def _on_subscribe(self, _c: Any, _u: Any, mid: int, _codes: Any, _p: Any) -> None:
        with self._lock:
            self._subscribed.setdefault(mid, threading.Event()).set()

    def _on_message(self, _c: Any, _u: Any, msg: mqtt.MQTTMessage) -> None:
        match = next(
            (
                (k, h)
                for t, (k, h) in self._handlers.items()
                if mqtt.topic_matches_sub(t, msg.topic)
            ),
            None,
        )
        if match is None:
            return
        kind, handler = match
        try:
            message = json.loads(msg.payload)
        except (UnicodeDecodeError, json.JSONDecodeError) as err:
            self.on_invalid(msg.topic, kind, [f"not JSON: {err}"])
            return
        found = problems(kind, message)
        if found:
            self.on_invalid(msg.topic, kind, found)
            return
        handler(msg.topic, message)

    def send(
        self, topic_name: str, kind: str, message: dict[str, Any], retain: bool = False
    ) -> None:
        """Check the message against its schema, then publish it with its topic's QoS."""
        validate(kind, message)
        self._client.publish(topic_name, json.dumps(message), qos=QOS[kind], retain=retain)

    def close(self) -> None:
        """Disconnect cleanly (no last will is sent)."""
        self._client.disconnect()
        self._client.loop_stop()
