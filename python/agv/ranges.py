"""The rules a configuration value must follow (an interval, a set of choices, a URL) and the
error that names a value breaking one; the configuration, the simulator's configuration, the
dashboard's sliders and the generated documentation all read the same rule tables."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Protocol
from urllib.parse import urlsplit


class ConfigError(ValueError):
    """A configuration file or override is invalid; the message names the key and the value."""


class Rule(Protocol):
    """What a value must be: accepts() decides, needs() says it in words, shown() in a table."""

    def accepts(self, value: Any) -> bool: ...

    def needs(self) -> str: ...

    def shown(self) -> str: ...

    def probes(self) -> list[float]: ...


def _number(value: float | None) -> str:
    """A number with up to 6 significant digits."""
    return f"{value:.6g}" if value is not None else ""


@dataclass(frozen=True)
class Range:
    """A checked interval of finite numbers. `text` says the rule in words when it depends on
    other keys: such a rule is checked by its section's own code, not by check_fields."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    text: str = ""

    def accepts(self, value: Any) -> bool:
        """True when value is a finite number inside the interval."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        if not math.isfinite(value):
            return False
        if self.lo is not None and (value < self.lo or (self.lo_open and value == self.lo)):
            return False
        return not (
            self.hi is not None and (value > self.hi or (self.hi_open and value == self.hi))
        )

    def shown(self) -> str:
        """The interval as the documentation's table prints it."""
        if self.text:
            return self.text
        if self.lo is None and self.hi is None:
            return "finite"
        if self.hi is None:
            return f"{'>' if self.lo_open else '≥'} {_number(self.lo)}"
        if self.lo is None:
            return f"{'<' if self.hi_open else '≤'} {_number(self.hi)}"
        left, right = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
        return f"{left}{_number(self.lo)}, {_number(self.hi)}{right}"

    def needs(self) -> str:
        """The rule as an error message says it."""
        shown = self.shown()
        if shown == "finite":
            return "a finite number"
        if shown[0] in "[(":
            return f"in {shown}"
        return shown.replace("≥", ">=").replace("≤", "<=")

    def probes(self) -> list[float]:
        """Values just inside and just outside each bound."""
        values: list[float] = []
        for bound in (self.lo, self.hi):
            if bound is not None:
                step = max(abs(bound) * 1e-6, 1e-9)
                values += [bound - step, bound, bound + step]
        return values


@dataclass(frozen=True)
class OneOf:
    """One of a few values."""

    choices: tuple[Any, ...]

    def accepts(self, value: Any) -> bool:
        """True when value is one of the choices (True is not 1)."""
        return not isinstance(value, bool) and value in self.choices

    def shown(self) -> str:
        """The choices as the table prints them."""
        return " or ".join(f"`{c}`" if isinstance(c, str) else str(c) for c in self.choices)

    def needs(self) -> str:
        """The rule as an error message says it."""
        return "one of " + ", ".join(str(c) for c in self.choices)

    def probes(self) -> list[float]:
        """The numeric choices and their neighbours."""
        numbers = [c for c in self.choices if isinstance(c, int | float)]
        return [float(n + d) for n in numbers for d in (-1, 0, 1)]


@dataclass(frozen=True)
class HttpUrl:
    """Empty, or an http:// or https:// URL with a host (and a valid port)."""

    def accepts(self, value: Any) -> bool:
        """True for "" or a URL such as http://host:8080."""
        if not isinstance(value, str):
            return False
        if value == "":
            return True
        try:
            parts = urlsplit(value)
            parts.port  # noqa: B018 -- raises ValueError on a bad port
        except ValueError:
            return False
        return parts.scheme in ("http", "https") and bool(parts.hostname)

    def shown(self) -> str:
        """The rule as the table prints it."""
        return "empty or `http://HOST[:PORT]`"

    def needs(self) -> str:
        """The rule as an error message says it."""
        return "empty or a URL such as http://HOST:PORT"

    def probes(self) -> list[float]:
        """No numeric probes."""
        return []


def refusal(key: str, value: Any, rule: Rule) -> ConfigError:
    """The error for a value that breaks its rule: the key, the value and what is allowed."""
    needs = rule.needs()
    if isinstance(value, float) and not math.isfinite(value):
        bound = "" if needs == "a finite number" else f" {needs}"
        return ConfigError(f"{key}={value!r} must be a finite number{bound}")
    if needs.startswith("in ") and isinstance(value, int | float):
        return ConfigError(f"{key}={value!r} is outside {needs[3:]}")
    return ConfigError(f"{key}={value!r} must be {needs}")


def check_value(key: str, value: Any, rule: Rule) -> None:
    """ConfigError unless value follows the rule; tuples are checked element by element."""
    if isinstance(value, tuple):
        for item in value:
            check_value(key, item, rule)
        return
    if not rule.accepts(value):
        raise refusal(key, value, rule)


def leaves(obj: Any, prefix: str) -> Iterator[tuple[str, Any]]:
    """(dotted key, value) of every plain value of a configuration dataclass, depth first."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            yield from leaves(value, f"{prefix}{f.name}.")
        elif isinstance(value, tuple) and value and dataclasses.is_dataclass(value[0]):
            for i, item in enumerate(value):
                yield from leaves(item, f"{prefix}{f.name}[{i}].")
        else:
            yield f"{prefix}{f.name}", value


def rule_key(key: str) -> str:
    """The rule table's key of a leaf: list indices dropped (arm.motion[2].x -> arm.motion.x)."""
    while "[" in key:
        head, _, rest = key.partition("[")
        key = head + rest.partition("]")[2]
    return key


def check_fields(obj: Any, prefix: str, rules: Mapping[str, Rule]) -> None:
    """ConfigError for the first value of obj (a dataclass named prefix) that breaks its rule;
    rules with words of their own (Range.text) are left to the section's code."""
    for key, value in leaves(obj, prefix):
        rule = rules.get(rule_key(key))
        if rule is None or (isinstance(rule, Range) and rule.text):
            continue
        check_value(key, value, rule)
