"""A robot as a VDA 5050 AGV: it takes orders and instant actions over MQTT, drives the
released base node by node, runs `pick` and `drop` where the order says, and publishes its
`connection`, `factsheet`, `state` (on every event and at least once a second) and
`visualization` (10 Hz). Motion is the Vehicle's business; this module speaks the protocol."""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from typing import Any, Protocol

from agv.map import CellMap
from agv.vda5050.factsheet import SUPPORTED_ACTIONS, VehicleSpec, factsheet
from agv.vda5050.link import BrokerUrl, Credentials, Link
from agv.vda5050.map_units import agv_position, to_m, to_mm
from agv.vda5050.messages import Headers
from agv.vda5050.order_book import ActionRecord, Node, OrderBook, Rejection, Verdict
from agv.vda5050.topics import topic

LOG = logging.getLogger("agv.vda5050")


class VehicleError(RuntimeError):
    """The vehicle could not do what it was asked (lost the line, no drop area, ...)."""


class Vehicle(Protocol):
    """What the agent needs of a robot (the simulated one or the JETANK)."""

    @property
    def holding(self) -> bool:
        """The gripper holds the object."""

    def pose_mm(self) -> tuple[float, float, float]:
        """x_mm, y_mm, heading_rad in the cell frame."""

    def speed_mm_s(self) -> float:
        """Forward speed now."""

    def drive(self, nodes: list[str], on_node: Callable[[str], bool]) -> None:
        """Drive from nodes[0] (where it stands) along the tape through every node; after
        each node reached call on_node, and stop there if it says False."""

    def pick(self) -> None:
        """Take the object at the source."""

    def drop(self, point_mm: tuple[float, float] | None) -> tuple[float, float]:
        """Place the object at the point (cell frame), or where the edge server says when None;
        the point used."""

    def set_paused(self, paused: bool) -> None:
        """Hold every motion at the next safe point, or go on."""


class Agent:
    """The VDA 5050 side of one robot."""

    def __init__(
        self,
        vehicle: Vehicle,
        cell_map: CellMap,
        serial: str,
        start_node: str,
        spec: VehicleSpec,
        state_period_s: float = 1.0,
        visualization_period_s: float = 0.1,
    ) -> None:
        self.vehicle, self.cell_map, self.serial, self.spec = vehicle, cell_map, serial, spec
        self.headers = Headers(serial)
        self.book = OrderBook(
            serial,
            SUPPORTED_ACTIONS,
            known_node=cell_map.nodes.__contains__,
            reachable_now=lambda node: node.node_id == self.at_node,
        )
        self.at_node = start_node
        self.book.last_node_id = start_node
        self.state_period_s, self.visualization_period_s = state_period_s, visualization_period_s
        self.paused = False
        self.driving = False
        self.errors: list[Rejection] = []
        self._lock = threading.RLock()
        self._work = threading.Event()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.link: Link | None = None
        self.on_event: Callable[[str], None] = lambda _what: None  # tests and logs listen here

    # -- connection --------------------------------------------------------------------------

    def connect(self, url: str, credentials: Credentials) -> None:
        """Connect with the last will, go ONLINE, publish the factsheet, start the loops."""
        will = self._connection("CONNECTIONBROKEN")
        self.link = Link(
            BrokerUrl.parse(url), credentials, self.serial, will=(self._t("connection"), will)
        )
        self.link.on_invalid = self._invalid_message
        self.link.connect()
        self.link.listen(self._t("order"), "order", lambda _t, m: self._on_order(m))
        self.link.listen(
            self._t("instantActions"), "instantActions", lambda _t, m: self._on_instant(m)
        )
        self.link.send(self._t("connection"), "connection", self._connection("ONLINE"), retain=True)
        self.publish_factsheet()
        self.publish_state()
        for target in (self._worker, self._state_loop, self._visualization_loop):
            thread = threading.Thread(
                target=target, name=f"{self.serial}-{target.__name__}", daemon=True
            )
            thread.start()
            self._threads.append(thread)

    def disconnect(self) -> None:
        """Go OFFLINE in an orderly way and stop the loops."""
        self._stop.set()
        self._work.set()
        if self.link is not None:
            self.link.send(
                self._t("connection"), "connection", self._connection("OFFLINE"), retain=True
            )
            self.link.close()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(timeout=5)

    def _t(self, name: str) -> str:
        return topic(self.serial, name)

    def _connection(self, state: str) -> dict[str, Any]:
        return self.headers.next("connection") | {"connectionState": state}

    # -- incoming ----------------------------------------------------------------------------

    def _invalid_message(self, where: str, kind: str, found: list[str]) -> None:
        with self._lock:
            why = f"{kind} message on {where} refused: " + "; ".join(found[:3])
            self.errors = [e for e in self.errors if e.error_type != "validationError"]
            self.errors.append(Rejection("validationError", why, (("topic", where),)))
        self.publish_state()

    def _on_order(self, message: dict[str, Any]) -> None:
        with self._lock:
            verdict, rejection = self.book.receive(message)
            if verdict in (Verdict.ACCEPTED_NEW, Verdict.ACCEPTED_UPDATE):
                self.errors = [e for e in self.errors if e.error_type != "validationError"]
        LOG.info(
            "%s: order %s/%s %s %s",
            self.serial,
            message.get("orderId"),
            message.get("orderUpdateId"),
            verdict.value,
            rejection.description if rejection else "",
        )
        self.on_event(f"order {verdict.value}")
        self._work.set()
        self.publish_state()

    def _on_instant(self, message: dict[str, Any]) -> None:
        with self._lock:
            records = self.book.add_instant(message["actions"])
        for record in records:
            self._instant(record)
        self.publish_state()

    def _instant(self, record: ActionRecord) -> None:
        kind = record.action_type
        if kind == "startPause" or kind == "stopPause":
            self.paused = kind == "startPause"
            self.vehicle.set_paused(self.paused)
            self._finish(record)
            self._work.set()
        elif kind == "cancelOrder":
            self._cancel(record)
        elif kind == "stateRequest":
            self._finish(record)
        elif kind == "factsheetRequest":
            self.publish_factsheet()
            self._finish(record)
        else:
            self._fail(
                record,
                f"instant action {kind!r} is not supported",
                Rejection(
                    "noInstantActionError",
                    f"{kind} not supported",
                    (("actionId", record.action_id),),
                ),
            )
        self.on_event(f"instant {kind} {record.status}")

    def _cancel(self, record: ActionRecord) -> None:
        with self._lock:
            if not self.book.cancel():
                self._fail(
                    record,
                    "no order to cancel",
                    Rejection(
                        "noOrderToCancel",
                        "there is no order to cancel",
                        (("actionId", record.action_id),),
                    ),
                )
                return
            # the robot stops at the next node (it does not stop between nodes); the drive
            # loop finishes the cancelOrder there
            record.status = "RUNNING" if self.driving else "FINISHED"
            self._cancelling = record if self.driving else None

    def _finish(self, record: ActionRecord, result: str = "") -> None:
        with self._lock:
            record.status, record.result_description = "FINISHED", result

    def _fail(self, record: ActionRecord, result: str, error: Rejection | None = None) -> None:
        with self._lock:
            record.status, record.result_description = "FAILED", result
            if error is not None:
                self.errors.append(error)

    # -- the work ----------------------------------------------------------------------------

    _cancelling: ActionRecord | None = None

    def _worker(self) -> None:
        while not self._stop.is_set():
            self._work.wait(timeout=0.2)
            self._work.clear()
            while not self._stop.is_set() and not self.paused and self._step():
                pass

    def _step(self) -> bool:
        """Do the next piece of the order: run a node's actions or drive a stretch. False when
        there is nothing to do until the next order (update)."""
        with self._lock:
            ahead = self.book.base_ahead()
            if not ahead:
                return False
            if ahead[0].node_id == self.at_node:
                # the order starts where the robot stands (it always stops on a node): reached
                node = self.book.reach_node(ahead[0].sequence_id)
            else:
                node = None
                stretch = self._stretch(ahead)
                self.driving = True  # under the lock: a cancelOrder now waits for the drive
        if node is not None:
            self._run_actions(node)
            return True
        return self._drive(stretch)

    @staticmethod
    def _stretch(ahead: list[Node]) -> list[Node]:
        """The nodes to drive through now: up to the first with actions, or the decision point."""
        for i, node in enumerate(ahead):
            if node.actions:
                return ahead[: i + 1]
        return ahead

    def _drive(self, stretch: list[Node]) -> bool:
        pending = list(stretch)

        def reached(node_id: str) -> bool:
            with self._lock:
                node = pending.pop(0)
                if node.node_id != node_id:
                    raise VehicleError(f"reached {node_id}, expected {node.node_id}")
                self.at_node = node_id
                cancelled = self._cancelling is not None
                if cancelled:  # the order is gone: only the position is kept
                    self.book.last_node_id = node_id
                    self.book.last_node_sequence_id = node.sequence_id
                else:
                    self.book.reach_node(node.sequence_id)
            self.publish_state()
            return not cancelled

        self.publish_state()
        try:
            self.vehicle.drive([self.at_node] + [n.node_id for n in stretch], reached)
        except VehicleError as err:
            self._vehicle_failed(str(err))
            return False
        finally:
            self.driving = False
        with self._lock:
            cancelling, self._cancelling = self._cancelling, None
        if cancelling is not None:
            self._finish(cancelling)
            self.publish_state()
            return False
        if stretch[-1].node_id == self.at_node and stretch[-1].actions:
            self._run_actions(stretch[-1])
        return True

    def _run_actions(self, node: Node) -> None:
        for action in node.actions:
            record = self.book.actions[action["actionId"]]
            if record.status != "WAITING":
                continue
            self._run_action(record)
            if record.status == "FAILED":
                break

    def _run_action(self, record: ActionRecord) -> None:
        with self._lock:
            record.status = "RUNNING"
        self.publish_state()
        try:
            if record.action_type == "pick":
                self.vehicle.pick()
                self._finish(record, "object held")
            elif record.action_type == "drop":
                point = self._drop_point(record)
                placed = self.vehicle.drop(point)
                self._finish(record, f"placed at ({to_m(placed[0]):.4f}, {to_m(placed[1]):.4f}) m")
            else:
                self._fail(record, f"{record.action_type} cannot run at a node")
        except (VehicleError, ValueError) as err:
            self._fail(
                record,
                str(err),
                Rejection("actionFailed", str(err), (("actionId", record.action_id),)),
            )
        self.on_event(f"action {record.action_type} {record.status}")
        self.publish_state()

    @staticmethod
    def _drop_point(record: ActionRecord) -> tuple[float, float] | None:
        params = record.parameters
        if "dropPointX" not in params and "dropPointY" not in params:
            return None  # the robot asks the edge server, as without a master
        try:
            x, y = float(params["dropPointX"]), float(params["dropPointY"])
        except (KeyError, TypeError, ValueError):
            raise ValueError("drop needs both dropPointX and dropPointY as numbers (m)") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"drop point ({x}, {y}) m is not finite")
        return to_mm(x), to_mm(y)

    def _vehicle_failed(self, why: str) -> None:
        with self._lock:
            self.errors.append(Rejection("vehicleError", why, (("orderId", self.book.order_id),)))
            self.book.cancel()
        self.on_event(f"vehicle failed: {why}")
        self.publish_state()

    # -- outgoing ----------------------------------------------------------------------------

    def state(self) -> dict[str, Any]:
        """The state message as of now."""
        x, y, heading = self.vehicle.pose_mm()
        with self._lock:
            book = self.book
            return self.headers.next("state") | {
                "orderId": book.order_id,
                "orderUpdateId": book.order_update_id,
                "lastNodeId": book.last_node_id,
                "lastNodeSequenceId": book.last_node_sequence_id,
                "nodeStates": book.node_states(),
                "edgeStates": book.edge_states(),
                "driving": self.driving,
                "paused": self.paused,
                "agvPosition": agv_position(self.cell_map, x, y, _wrap(heading)),
                "velocity": {"vx": to_m(self.vehicle.speed_mm_s()), "vy": 0.0, "omega": 0.0},
                "loads": [{"loadType": "object", "loadPosition": "gripper"}]
                if self.vehicle.holding
                else [],
                "actionStates": book.action_states(),
                "batteryState": {"batteryCharge": 100.0, "charging": False},
                "operatingMode": "AUTOMATIC",
                "errors": book.error_states() + [e.as_error() for e in self.errors],
                "safetyState": {"eStop": "NONE", "fieldViolation": False},
            }

    def publish_state(self) -> None:
        """Publish `state` now."""
        if self.link is not None:
            self.link.send(self._t("state"), "state", self.state())

    def publish_factsheet(self) -> None:
        """Publish the `factsheet` (retained)."""
        if self.link is not None:
            self.link.send(
                self._t("factsheet"), "factsheet", factsheet(self.headers, self.spec), retain=True
            )

    def _state_loop(self) -> None:
        while not self._stop.wait(self.state_period_s):
            self.publish_state()

    def _visualization_loop(self) -> None:
        while not self._stop.wait(self.visualization_period_s):
            if self.link is None:
                continue
            x, y, heading = self.vehicle.pose_mm()
            message = self.headers.next("visualization") | {
                "agvPosition": agv_position(self.cell_map, x, y, _wrap(heading)),
                "velocity": {"vx": to_m(self.vehicle.speed_mm_s()), "vy": 0.0, "omega": 0.0},
            }
            self.link.send(self._t("visualization"), "visualization", message)


def _wrap(angle_rad: float) -> float:
    """theta in [-pi, pi] as the schema asks."""
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))
