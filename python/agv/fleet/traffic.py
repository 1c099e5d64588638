"""Traffic control by reservation, as a fixed-block railway signals it: every node and every
tape edge is a block held by at most one robot. A robot's base is released from where it stands
to a safe stop (a dead end, the source or a terminal spur, or a node of a one-way stretch) only
when every block on the way is free; the blocks behind it are freed as it reports passing them.

Two robots can then never be on the same node or edge. A cycle of robots waiting for each other
(a deadlock) is found in the wait-for graph and reported, never silently waited out; the job
assignment keeps it from forming on a single-lane tree (a robot leaves the source only toward a
free spur)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

Block = str  # a node id, or "a|b" for the edge between nodes a and b (sorted)


def edge_block(a: str, b: str) -> Block:
    """The block of the tape edge between two nodes, whichever way it is driven."""
    return "|".join(sorted((a, b)))


def blocks_of(path: list[str]) -> list[Block]:
    """The blocks a robot holds while driving along the node path, in order."""
    out: list[Block] = [path[0]]
    for a, b in zip(path, path[1:], strict=False):
        out += [edge_block(a, b), b]
    return out


class TrafficError(ValueError):
    """A request that traffic control cannot take (unknown robot, a path not from its node)."""


@dataclass
class RobotTraffic:
    """What traffic control knows of one robot."""

    at: str  # the last node it reported
    path: list[str] = field(default_factory=list)  # the whole way it wants to go, from `at`
    released_to: int = 0  # index into path of the last released node
    held: list[Block] = field(default_factory=list)


class Traffic:
    """Block reservations for every robot of one cell."""

    def __init__(self, safe_stops: Iterable[str]) -> None:
        self.safe_stops = frozenset(safe_stops)
        self.robots: dict[str, RobotTraffic] = {}
        self.holder: dict[Block, str] = {}

    def place(self, robot: str, node: str) -> None:
        """A robot stands at a node (at start, or seen again after a broken connection)."""
        if self.holder.get(node, robot) != robot:
            raise TrafficError(f"{robot} placed at {node}, which {self.holder[node]} holds")
        self._free(robot)
        self.robots[robot] = RobotTraffic(at=node, held=[node])
        self.holder[node] = robot

    def want(self, robot: str, path: list[str]) -> None:
        """The robot's next journey, as a node path starting where it stands."""
        state = self._state(robot)
        if not path or path[0] != state.at:
            raise TrafficError(f"{robot} stands at {state.at}; a path must start there: {path}")
        if state.path and state.at != state.path[-1]:
            raise TrafficError(f"{robot} is still on its way to {state.path[-1]}")
        state.path, state.released_to = list(path), 0

    def release(self, robot: str) -> list[str] | None:
        """Release the robot's path further, to the farthest safe stop whose blocks are all
        free; the newly released nodes (starting with the node it is released from), or None
        if the next stretch is blocked."""
        state = self._state(robot)
        start = state.released_to
        if start >= len(state.path) - 1:
            return None
        stop = None
        for end in self._stops_after(state, start):
            if not self._free_for(robot, blocks_of(state.path[start : end + 1])):
                break
            stop = end
        if stop is None:
            return None
        for block in blocks_of(state.path[start : stop + 1]):
            if self.holder.get(block) != robot:
                self.holder[block] = robot
                state.held.append(block)
        state.released_to = stop
        return state.path[start : stop + 1]

    def passed(self, robot: str, node: str) -> None:
        """The robot reached this node of its released path: free every block behind it."""
        state = self._state(robot)
        ahead = state.path[: state.released_to + 1]
        if node not in ahead:
            raise TrafficError(f"{robot} reports {node}, not on its released path {ahead}")
        index = ahead.index(node)
        state.path, state.released_to = state.path[index:], state.released_to - index
        state.at = node
        keep = set(blocks_of(state.path[: state.released_to + 1]))
        for block in [b for b in state.held if b not in keep]:
            state.held.remove(block)
            del self.holder[block]

    def blocked_by(self, robot: str) -> set[str]:
        """The robots holding a block on the robot's next stretch (empty: it may go)."""
        state = self._state(robot)
        if state.released_to >= len(state.path) - 1:
            return set()
        nxt = next(iter(self._stops_after(state, state.released_to)))
        blocks = blocks_of(state.path[state.released_to : nxt + 1])
        return {self.holder[b] for b in blocks if self.holder.get(b, robot) != robot}

    def deadlocked(self) -> list[list[str]]:
        """Every cycle in the wait-for graph (robots that wait for each other forever)."""
        waits = {r: self.blocked_by(r) for r in self.robots}
        cycles: list[list[str]] = []
        for start in sorted(waits):
            cycle = _cycle_from(start, waits)
            if cycle and min(cycle) == start and cycle not in cycles:
                cycles.append(cycle)
        return cycles

    def _stops_after(self, state: RobotTraffic, start: int) -> list[int]:
        last = len(state.path) - 1
        return [
            i for i in range(start + 1, last + 1) if state.path[i] in self.safe_stops or i == last
        ]

    def _free_for(self, robot: str, blocks: list[Block]) -> bool:
        return all(self.holder.get(b, robot) == robot for b in blocks)

    def _state(self, robot: str) -> RobotTraffic:
        if robot not in self.robots:
            raise TrafficError(f"unknown robot {robot!r}: place it first")
        return self.robots[robot]

    def _free(self, robot: str) -> None:
        old = self.robots.pop(robot, None)
        for block in old.held if old else []:
            self.holder.pop(block, None)


def _cycle_from(start: str, waits: dict[str, set[str]]) -> list[str]:
    """A wait-for cycle through `start`, by depth-first search (empty if none)."""
    stack: list[tuple[str, list[str]]] = [(start, [start])]
    while stack:
        robot, trail = stack.pop()
        for other in sorted(waits.get(robot, ())):
            if other == start:
                return trail
            if other not in trail:
                stack.append((other, [*trail, other]))
    return []
