"""The VDA 5050 topic layout (section 6.3) and the QoS each topic asks (section 6.2)."""

from __future__ import annotations

import re

INTERFACE_NAME = "uagv"
MAJOR_VERSION = "v2"
PROTOCOL_VERSION = "2.1.0"
MANUFACTURER = "agv-edge"

# What an AGV publishes, and what it subscribes to; the master control the other way round.
AGV_PUBLISHES = ("state", "connection", "visualization", "factsheet")
AGV_SUBSCRIBES = ("order", "instantActions")
TOPICS = AGV_PUBLISHES + AGV_SUBSCRIBES

# QoS 0 for everything but `connection`, which is QoS 1 (and retained).
QOS = {name: 0 for name in TOPICS} | {"connection": 1}

# Serial numbers and manufacturers: A-Z a-z 0-9 _ . : - (no '/', no '$', no wildcards).
_NAME = re.compile(r"^[A-Za-z0-9_.:\-]+$")


class TopicError(ValueError):
    """A manufacturer, serial number or topic name that VDA 5050 does not allow."""


def check_name(what: str, value: str) -> str:
    """The value if it is a valid VDA 5050 topic level, else a TopicError naming it."""
    if not _NAME.match(value):
        raise TopicError(f"{what} {value!r}: only A-Z a-z 0-9 _ . : - are allowed")
    return value


def topic(serial: str, name: str, manufacturer: str = MANUFACTURER) -> str:
    """`uagv/v2/<manufacturer>/<serial>/<name>` for one of the six VDA 5050 topics."""
    if name not in TOPICS:
        raise TopicError(f"topic {name!r}: one of {', '.join(TOPICS)}")
    levels = (check_name("manufacturer", manufacturer), check_name("serial number", serial))
    return "/".join((INTERFACE_NAME, MAJOR_VERSION, *levels, name))


def all_robots(name: str, manufacturer: str = MANUFACTURER) -> str:
    """The subscription filter for one topic of every robot of a manufacturer."""
    if name not in TOPICS:
        raise TopicError(f"topic {name!r}: one of {', '.join(TOPICS)}")
    return "/".join(
        (INTERFACE_NAME, MAJOR_VERSION, check_name("manufacturer", manufacturer), "+", name)
    )
