"""The latency benchmark's summary: median and p95 per stage and kind of request, the warm
path's share, stages a kind did not run left out, and a table with one row per stage."""

from __future__ import annotations

import argparse

import pytest
from bench_edge_latency import KINDS, STAGES, print_table, summarize


def fake_rows(warm: bool, base_ms: float) -> list[dict[str, float]]:
    rows = []
    for i in range(20):
        total = base_ms + i
        row = {"fetch_ms": 0.0, "decode_ms": 20.0, "markers_ms": 10.0, "total_ms": total}
        row.update({"warm_ms": 5.0} if warm else {"unet_ms": 40.0})
        row.update(client_ms=total + 2, cpu_ms=total, after_total_ms=2.0, warm=float(warm))
        rows.append(row)
    return rows


def test_summary_has_every_kind_and_stage(capsys: pytest.CaptureFixture[str]) -> None:
    rows = {k: fake_rows(k.endswith("warm"), 50.0 if k.endswith("warm") else 120.0) for k in KINDS}
    report = summarize(rows, argparse.Namespace(scenes=2, repeat=10, seed=1, threads=1))
    post_warm = report["kinds"]["post_warm"]
    assert post_warm["warm_rate"] == 1.0 and report["kinds"]["post_cold"]["warm_rate"] == 0.0
    assert "unet_ms" not in post_warm["stages"] and post_warm["stages"]["warm_ms"]["median"] == 5
    assert post_warm["stages"]["total_ms"] == {"median": 59.5, "p95": 68.05}
    assert report["warm_total_ms"]["median"] == 59.5  # POST and camera fetch pooled
    print_table(report)
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 + len(STAGES) + 3 + 2  # header, stages, extras, warm rate, footer
    cold_only = ["40.0", "40.0", "-", "-"] * 2  # post cold, post warm, camera cold, camera warm
    assert lines[2 + STAGES.index("unet_ms")].split()[1:] == cold_only
