"""The request log: in memory, and shared through SQLite by several processes (as the workers of
one gunicorn server share it), bounded, private, and drawable from any process."""

from __future__ import annotations

import multiprocessing
import os
import pickle
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from edge.serve.reqlog import (
    MemoryRequestLog,
    RequestRecord,
    SharedRequestLog,
    open_request_log,
)


def record(i: int, result: object = None) -> RequestRecord:
    return RequestRecord(
        f"req{i:04d}", {"request_id": f"req{i:04d}", "n": i}, b"jpeg%d" % i, 0.5, result
    )


@pytest.fixture
def log_path(tmp_path: Path) -> Path:
    folder = tmp_path / "private"
    folder.mkdir(mode=0o700)
    return folder / "requests.sqlite3"


@pytest.mark.parametrize("kind", ["memory", "shared"])
def test_holds_the_last_records_newest_first(kind: str, log_path: Path) -> None:
    log = open_request_log(str(log_path) if kind == "shared" else "", 3)
    assert isinstance(log, SharedRequestLog if kind == "shared" else MemoryRequestLog)
    for i in range(5):
        log.add(record(i))
    assert [s["n"] for s in log.summaries()] == [4, 3, 2]
    assert log.get("req0001") is None  # dropped as too old
    got = log.get("req0003")
    assert got is not None and (got.image_jpeg, got.scale, got.summary["n"]) == (b"jpeg3", 0.5, 3)


@pytest.mark.parametrize("capacity", [0, -1])
def test_capacity_below_one_is_refused(capacity: int, log_path: Path) -> None:
    with pytest.raises(ValueError, match=f"capacity must be >= 1, not {capacity}"):
        MemoryRequestLog(capacity)
    with pytest.raises(ValueError, match="capacity"):
        SharedRequestLog(log_path, capacity)


def test_the_result_comes_back_equal(log_path: Path) -> None:
    result = {"drop_point_mm": np.array([12.5, -3.25]), "markers": [(1, 2), (3, 4)]}
    SharedRequestLog(log_path, 5).add(record(7, result))
    got = SharedRequestLog(log_path, 5).get("req0007")  # a second opener: another worker
    assert got is not None
    np.testing.assert_array_equal(got.result["drop_point_mm"], result["drop_point_mm"])
    assert got.result["markers"] == [(1, 2), (3, 4)]


def test_a_result_that_no_longer_unpickles_draws_the_image_alone(log_path: Path) -> None:
    log = SharedRequestLog(log_path, 5)
    log.add(record(1, {"x": 1}))
    broken = pickle.dumps({"x": 1})[:-3]  # as if written by a version whose classes are gone
    with sqlite3.connect(log_path) as db:
        db.execute("UPDATE requests SET result = ? WHERE request_id = 'req0001'", (broken,))
    got = log.get("req0001")
    assert got is not None and got.result is None and got.image_jpeg == b"jpeg1"


def _child_adds(path: str, first: int, capacity: int = 100) -> None:
    log = SharedRequestLog(path, capacity)
    for i in range(first, first + 20):
        log.add(record(i))


def test_processes_share_one_log(log_path: Path) -> None:
    parent = SharedRequestLog(log_path, 100)
    parent.add(record(0))  # the parent's connection exists before the fork: the children's
    ctx = multiprocessing.get_context("fork")  # inherit it and must open their own
    children = [ctx.Process(target=_child_adds, args=(str(log_path), 1 + 20 * k)) for k in range(3)]
    for c in children:
        c.start()
    for c in children:
        c.join(timeout=30)
        assert c.exitcode == 0
    held = {s["n"] for s in parent.summaries()}
    assert held == set(range(61))
    assert parent.get("req0042") is not None


def test_the_bound_holds_across_processes(log_path: Path) -> None:
    ctx = multiprocessing.get_context("fork")
    children = [ctx.Process(target=_child_adds, args=(str(log_path), 20 * k, 10)) for k in range(2)]
    for c in children:
        c.start()
    for c in children:
        c.join(timeout=30)
        assert c.exitcode == 0
    with sqlite3.connect(log_path) as db:
        (rows,) = db.execute("SELECT COUNT(*) FROM requests").fetchone()
    assert rows == 10
    assert len(SharedRequestLog(log_path, 10).summaries()) == 10


def test_the_file_is_created_private(log_path: Path) -> None:
    SharedRequestLog(log_path, 5).add(record(1))
    assert log_path.stat().st_mode & 0o777 == 0o600


def test_a_log_others_could_write_is_refused(tmp_path: Path) -> None:
    open_dir = tmp_path / "open"
    open_dir.mkdir()
    os.chmod(open_dir, 0o777)
    with pytest.raises(PermissionError, match=r"writable by nobody else .*drwxrwxrwx"):
        SharedRequestLog(open_dir / "requests.sqlite3", 5)
    private = tmp_path / "private"
    private.mkdir(mode=0o700)
    (private / "requests.sqlite3").touch(mode=0o666)
    os.chmod(private / "requests.sqlite3", 0o666)
    with pytest.raises(PermissionError, match="-rw-rw-rw-"):
        SharedRequestLog(private / "requests.sqlite3", 5)


def test_a_missing_directory_is_named(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="nowhere"):
        SharedRequestLog(tmp_path / "nowhere" / "requests.sqlite3", 5)
