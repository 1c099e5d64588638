"""The log of the last requests (for the edge UI and the robot's dashboard): in memory for one
process, or in a SQLite file that every gunicorn worker of one server shares, so a request logged
by one worker can be listed and drawn by any other."""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import sqlite3
import stat
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np

SQLITE_BUSY_TIMEOUT_S = 5.0  # a worker waits at most this long for another's write


@dataclass
class RequestRecord:
    """One handled request: its summary (JSON-able) and what is needed to draw it."""

    request_id: str
    summary: dict[str, Any]
    image_jpeg: bytes | None = None  # small copy, JPEG: the log holds many requests
    scale: float = 1.0
    result: Any = None  # DeliveryResult or None
    extra: dict[str, Any] = field(default_factory=dict)

    def image_small_bgr(self) -> np.ndarray | None:
        """The small copy of the request's image, decoded (None if the request had none)."""
        if self.image_jpeg is None:
            return None
        return cv2.imdecode(np.frombuffer(self.image_jpeg, np.uint8), cv2.IMREAD_COLOR)


class RequestLog(Protocol):
    """The last requests, newest last; what the service and the routes need of a log."""

    def add(self, record: RequestRecord) -> None:
        """Store a record, dropping the oldest beyond capacity."""

    def get(self, request_id: str) -> RequestRecord | None:
        """The record of a request id, if still held."""

    def summaries(self) -> list[dict[str, Any]]:
        """Summaries of the held requests, newest first."""


def _check_capacity(capacity: int) -> None:
    if capacity < 1:
        raise ValueError(f"request log capacity must be >= 1, not {capacity}")


class MemoryRequestLog:
    """The last `capacity` requests of this process, thread-safe."""

    def __init__(self, capacity: int) -> None:
        _check_capacity(capacity)
        self._capacity = capacity
        self._records: OrderedDict[str, RequestRecord] = OrderedDict()
        self._lock = threading.Lock()

    def add(self, record: RequestRecord) -> None:
        """Store a record, dropping the oldest beyond capacity."""
        with self._lock:
            self._records[record.request_id] = record
            while len(self._records) > self._capacity:
                self._records.popitem(last=False)

    def get(self, request_id: str) -> RequestRecord | None:
        """The record of a request id, if still held."""
        with self._lock:
            return self._records.get(request_id)

    def summaries(self) -> list[dict[str, Any]]:
        """Summaries of the held requests, newest first."""
        with self._lock:
            return [r.summary for r in reversed(self._records.values())]


_SCHEMA = """
CREATE TABLE IF NOT EXISTS requests (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    request_id TEXT UNIQUE NOT NULL,
    summary TEXT NOT NULL,
    image_jpeg BLOB,
    scale REAL NOT NULL,
    result BLOB
)
"""


def check_private_path(path: Path) -> None:
    """Refuse a log file that someone else could write: its records are unpickled."""
    uid = os.getuid()
    for p in (path.parent, path):
        if not p.exists():
            continue
        st = p.stat()
        if st.st_uid != uid or st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
            raise PermissionError(
                f"request log {p} must be owned by this user and writable by nobody else "
                f"(owner uid {st.st_uid}, mode {stat.filemode(st.st_mode)})"
            )


class SharedRequestLog:
    """The last `capacity` requests in a SQLite file, shared by the processes of one server.

    Each thread of each process opens its own connection (SQLite connections may not cross
    threads or a fork). The drawing needs the pipeline's result object, which is pickled: the
    file must be private to the server's user (checked on open), as for Django's file cache.
    """

    def __init__(self, path: str | Path, capacity: int) -> None:
        _check_capacity(capacity)
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise FileNotFoundError(f"request log directory {self.path.parent} does not exist")
        check_private_path(self.path)
        if not self.path.exists():  # created private; SQLite gives its -wal/-shm the same mode
            with contextlib.suppress(FileExistsError):  # another worker was first
                os.close(os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        self._capacity = capacity
        self._local = threading.local()
        with self._connection() as db:
            db.execute(_SCHEMA)

    def _connection(self) -> sqlite3.Connection:
        """This thread's connection (a new one after a fork)."""
        db: sqlite3.Connection | None = getattr(self._local, "db", None)
        if db is None or getattr(self._local, "pid", None) != os.getpid():
            db = sqlite3.connect(self.path, timeout=SQLITE_BUSY_TIMEOUT_S)
            db.execute("PRAGMA journal_mode=WAL")  # readers do not block the writer
            db.execute("PRAGMA synchronous=NORMAL")  # a log: losing the last record is fine
            self._local.db, self._local.pid = db, os.getpid()
        return db

    def add(self, record: RequestRecord) -> None:
        """Store a record, dropping the oldest beyond capacity."""
        result = pickle.dumps(record.result) if record.result is not None else None
        row = (
            record.request_id,
            json.dumps(record.summary),
            record.image_jpeg,
            record.scale,
            result,
        )
        with self._connection() as db:  # one transaction
            db.execute(
                "INSERT OR REPLACE INTO requests "
                "(request_id, summary, image_jpeg, scale, result) VALUES (?, ?, ?, ?, ?)",
                row,
            )
            db.execute(
                "DELETE FROM requests WHERE seq <= (SELECT MAX(seq) FROM requests) - ?",
                (self._capacity,),
            )

    def get(self, request_id: str) -> RequestRecord | None:
        """The record of a request id, if still held."""
        row = (
            self._connection()
            .execute(
                "SELECT summary, image_jpeg, scale, result FROM requests WHERE request_id = ?",
                (request_id,),
            )
            .fetchone()
        )
        if row is None:
            return None
        summary, jpeg, scale, result = row
        return RequestRecord(request_id, json.loads(summary), jpeg, scale, _unpickle(result))

    def summaries(self) -> list[dict[str, Any]]:
        """Summaries of the held requests, newest first."""
        rows = (
            self._connection()
            .execute("SELECT summary FROM requests ORDER BY seq DESC LIMIT ?", (self._capacity,))
            .fetchall()
        )
        return [json.loads(s) for (s,) in rows]


def _unpickle(blob: bytes | None) -> Any:
    """The result of a record, or None if there is none or it was written by another version."""
    if blob is None:
        return None
    try:
        return pickle.loads(blob)  # noqa: S301 - the server's own private file (checked on open)
    except Exception:  # noqa: BLE001 - an older version's classes: draw the image alone
        return None


def open_request_log(path: str, capacity: int) -> RequestLog:
    """The shared log at `path`, or a log in memory when the path is empty."""
    if path:
        return SharedRequestLog(path, capacity)
    return MemoryRequestLog(capacity)
