"""Mosquitto's ACL for a VDA 5050 cell: each robot publishes only its own state, connection,
visualization and factsheet, and reads only its own order and instantActions; the master
control reads every robot's reports and writes every robot's commands."""

from __future__ import annotations

from collections.abc import Iterable

from agv.vda5050.topics import AGV_PUBLISHES, AGV_SUBSCRIBES, MANUFACTURER, all_robots, topic


def robot_rules(serial: str, manufacturer: str = MANUFACTURER) -> list[str]:
    """The ACL lines of one robot."""
    lines = [f"user {serial}"]
    lines += [f"topic write {topic(serial, name, manufacturer)}" for name in AGV_PUBLISHES]
    lines += [f"topic read {topic(serial, name, manufacturer)}" for name in AGV_SUBSCRIBES]
    return lines


def master_rules(master: str, manufacturer: str = MANUFACTURER) -> list[str]:
    """The ACL lines of a master control."""
    lines = [f"user {master}"]
    lines += [f"topic read {all_robots(name, manufacturer)}" for name in AGV_PUBLISHES]
    lines += [f"topic write {all_robots(name, manufacturer)}" for name in AGV_SUBSCRIBES]
    return lines


def acl_text(
    robots: Iterable[str], masters: Iterable[str], manufacturer: str = MANUFACTURER
) -> str:
    """The whole ACL file; anything it does not name is denied."""
    blocks = [robot_rules(s, manufacturer) for s in robots]
    blocks += [master_rules(m, manufacturer) for m in masters]
    return "\n\n".join("\n".join(block) for block in blocks) + "\n"
