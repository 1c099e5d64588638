"""tools/bench_missions.py's choice of light conditions and its strict JSON (the runs
themselves are the benchmark's to time)."""

from __future__ import annotations

import json
import math

import bench_missions
import pytest

from agv.config import AgvConfig, apply_overrides
from agv.sim.light_conditions import CONDITIONS, EARLIER, HARSH


def test_hard_runs_every_condition_and_the_changing_light() -> None:
    names = bench_missions.conditions_of("hard")
    assert names == [*HARSH, *EARLIER, "changing"]
    assert set(names) - {"changing"} == set(CONDITIONS)
    assert bench_missions.conditions_of("") == []
    assert bench_missions.conditions_of("dim_noise, tape_glare") == ["dim_noise", "tape_glare"]


def test_an_unknown_condition_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"unknown light conditions \['disco'\]"):
        bench_missions.conditions_of("dim,disco")


def test_each_condition_becomes_overrides_the_config_takes() -> None:
    named = apply_overrides(AgvConfig(), bench_missions.condition_overrides("flicker_120hz"))
    assert named.sim.light_condition == "flicker_120hz" and not named.run.lighting_changes
    changing = apply_overrides(named, bench_missions.condition_overrides("changing"))
    assert changing.sim.light_condition == "" and changing.run.lighting_changes


def test_the_json_line_has_no_nan() -> None:
    totals = {"a": math.nan, "conditions": {"dim": {"p95": math.nan, "jobs": 2}}, "b": 1.5}
    line = json.dumps(bench_missions._no_nan(totals), allow_nan=False)
    expected = {"a": None, "conditions": {"dim": {"p95": None, "jobs": 2}}, "b": 1.5}
    assert json.loads(line) == expected
