"""The VDA 5050 protocol header (section 6.4): a headerId counted per topic, the UTC time,
the protocol version, the manufacturer and the serial number."""

from __future__ import annotations

import itertools
from collections import defaultdict
from datetime import UTC, datetime
from typing import Any

from agv.vda5050.topics import MANUFACTURER, PROTOCOL_VERSION


def timestamp(now: datetime | None = None) -> str:
    """ISO 8601 in UTC as the specification writes it: 2017-04-15T11:40:03.12Z."""
    now = now or datetime.now(UTC)
    return now.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%S.") + f"{now.microsecond // 10000:02d}Z"


class Headers:
    """Header fields for one sender; each topic counts its own headerId from 0."""

    def __init__(self, serial_number: str, manufacturer: str = MANUFACTURER) -> None:
        self.serial_number, self.manufacturer = serial_number, manufacturer
        self._counters: defaultdict[str, itertools.count[int]] = defaultdict(itertools.count)

    def next(self, topic_name: str) -> dict[str, Any]:
        """The header of the next message on a topic."""
        return {
            "headerId": next(self._counters[topic_name]),
            "timestamp": timestamp(),
            "version": PROTOCOL_VERSION,
            "manufacturer": self.manufacturer,
            "serialNumber": self.serial_number,
        }
