"""A Mosquitto broker for one cell, started on a free loopback port with a generated
configuration: no anonymous clients, a random password per robot and per master control, and
the ACL of broker_acl. The files live in a private temporary directory removed at stop."""

from __future__ import annotations

import getpass
import os
import secrets
import shutil
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType

from agv.vda5050.broker_acl import acl_text
from agv.vda5050.topics import MANUFACTURER, check_name

MOSQUITTO_CANDIDATES = ("mosquitto", "/usr/sbin/mosquitto")
PASSWD_CANDIDATES = ("mosquitto_passwd", "/usr/bin/mosquitto_passwd")


class BrokerError(RuntimeError):
    """The broker could not be started (binary missing, port taken, bad configuration)."""


@dataclass(frozen=True)
class BrokerAccess:
    """Where the broker listens and the password of each client it admits."""

    host: str
    port: int
    passwords: dict[str, str] = field(repr=False)

    @property
    def url(self) -> str:
        """The broker's URL, as `--vda5050` takes it."""
        return f"mqtt://{self.host}:{self.port}"


def _find(candidates: tuple[str, ...], package: str) -> str:
    for name in candidates:
        path = shutil.which(name)
        if path:
            return path
    raise BrokerError(f"{candidates[0]} not found: install Debian's {package} package (make does)")


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on the host right now."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _write_private(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)


def _config_text(directory: Path, host: str, port: int) -> str:
    return "\n".join(
        [
            f"listener {port} {host}",
            "allow_anonymous false",
            f"password_file {directory / 'passwords'}",
            f"acl_file {directory / 'acl'}",
            "persistence false",
            # run as whoever started us: mosquitto started as root would drop to 'mosquitto',
            # who cannot read our private directory
            f"user {getpass.getuser()}",
            "log_dest stderr",
            "log_type error",
            "log_type warning",
            "log_type notice",
            "",
        ]
    )


class Broker:
    """A running Mosquitto, as a context manager: `with Broker(["agv-1"]) as access: ...`."""

    def __init__(
        self,
        robots: list[str],
        masters: tuple[str, ...] = ("master",),
        host: str = "127.0.0.1",
        port: int = 0,
        manufacturer: str = MANUFACTURER,
        start_timeout_s: float = 10.0,
    ) -> None:
        names = [check_name("serial number", s) for s in robots] + list(masters)
        if len(set(names)) != len(names):
            raise ValueError(f"client names must be unique: {names}")
        self.robots, self.masters = list(robots), tuple(masters)
        self.host, self.port, self.manufacturer = host, port, manufacturer
        self.start_timeout_s = start_timeout_s
        self._dir: Path | None = None
        self._process: subprocess.Popen[bytes] | None = None
        self.access: BrokerAccess | None = None

    def start(self) -> BrokerAccess:
        """Write the configuration, start mosquitto and wait until it accepts connections."""
        mosquitto = _find(MOSQUITTO_CANDIDATES, "mosquitto")
        self._dir = Path(tempfile.mkdtemp(prefix="agv-broker-"))
        passwords = {name: secrets.token_urlsafe(18) for name in [*self.robots, *self.masters]}
        self._write_files(passwords)
        port = self.port or free_port(self.host)
        _write_private(self._dir / "mosquitto.conf", _config_text(self._dir, self.host, port))
        log = open(self._dir / "mosquitto.log", "wb")  # noqa: SIM115 (kept for the process)
        self._process = subprocess.Popen(
            [mosquitto, "-c", str(self._dir / "mosquitto.conf")], stdout=log, stderr=log
        )
        log.close()
        self._wait_ready(port)
        self.access = BrokerAccess(self.host, port, passwords)
        return self.access

    def _write_files(self, passwords: dict[str, str]) -> None:
        assert self._dir is not None
        plain = "".join(f"{name}:{pw}\n" for name, pw in passwords.items())
        _write_private(self._dir / "passwords", plain)
        hashed = subprocess.run(
            [_find(PASSWD_CANDIDATES, "mosquitto"), "-U", str(self._dir / "passwords")],
            capture_output=True,
            text=True,
            timeout=30,
        )
        if hashed.returncode != 0:
            raise BrokerError(f"mosquitto_passwd failed: {hashed.stderr.strip()}")
        _write_private(self._dir / "acl", acl_text(self.robots, self.masters, self.manufacturer))

    def _wait_ready(self, port: int) -> None:
        assert self._process is not None
        deadline = time.monotonic() + self.start_timeout_s
        while time.monotonic() < deadline:
            if self._process.poll() is not None:
                raise BrokerError(f"mosquitto exited at start: {self.log_tail()}")
            try:
                with socket.create_connection((self.host, port), timeout=0.2):
                    return
            except OSError:
                time.sleep(0.05)
        self.stop()
        raise BrokerError(
            f"mosquitto did not listen on {self.host}:{port} within {self.start_timeout_s} s"
        )

    def log_tail(self, lines: int = 5) -> str:
        """The last lines mosquitto wrote (for error messages)."""
        if self._dir is None or not (self._dir / "mosquitto.log").exists():
            return ""
        text = (self._dir / "mosquitto.log").read_text(errors="replace").strip().splitlines()
        return " | ".join(text[-lines:])

    def stop(self) -> None:
        """Stop mosquitto and remove its files."""
        if self._process is not None and self._process.poll() is None:
            self._process.terminate()
            try:
                self._process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait(timeout=5)
        self._process = None
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None

    def __enter__(self) -> BrokerAccess:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
