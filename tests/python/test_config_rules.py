"""The one rule table of the robot configuration: every value has a rule, each section checks
its values wherever it is built (a file, --set, code), and the dashboard's sliders follow the
same rules as the configuration."""

from __future__ import annotations

import math

import pytest

from agv.config import (
    RULES,
    TUNABLE,
    TUNING_RANGES,
    AgvConfig,
    ConfigError,
    ControlConfig,
    apply_overrides,
    config_rules,
)
from agv.dashboard.controls import Controls, TuningError
from agv.edge_client import EdgeClientConfig
from agv.ranges import HttpUrl, OneOf, Range, leaves, rule_key
from agv.sim.config import DriveConfig, SimConfig
from arm.geometry import JointMotionLimits

# values without a rule of their own: checked when the run starts (the report folder, the map),
# free-form (the token, the serial port's name) or refused outright (NOT_SETTABLE)
FREE = {
    "run.out_dir",
    "run.map_path",
    "edge.api_token",
    "jetank.servo_port",
    "arm.stow_rad",
    "sim.lighting",
}


def test_every_value_but_the_flags_has_a_rule() -> None:
    rules = config_rules()
    keys = {rule_key(key) for key, value in leaves(AgvConfig(), "") if not isinstance(value, bool)}
    assert len(keys) > 150
    assert sorted(keys - set(rules) - FREE) == []
    assert sorted(set(rules) - keys) == []  # no rule for a key that is gone


def test_the_sliders_follow_the_configurations_rules() -> None:
    controls = Controls()
    for name in TUNABLE:
        rule = RULES[f"control.{name}"]
        assert isinstance(rule, Range)
        assert TUNING_RANGES[name] == (rule.lo, rule.hi)
        high = (rule.hi or 0.0) + 0.5
        with pytest.raises(TuningError) as slider:
            controls.update_tuning({name: high})
        with pytest.raises(ConfigError) as config:
            apply_overrides(AgvConfig(), [f"control.{name}={high}"])
        assert str(slider.value) == f"control.{name}={high} is outside [{rule.lo:g}, {rule.hi:g}]"
        assert str(config.value).endswith(str(slider.value))
        assert controls.update_tuning({name: rule.hi}) is not None  # the bound itself is fine
    with pytest.raises(TuningError, match="must be a finite number in"):
        controls.update_tuning({"kp": math.nan})


def test_a_section_built_in_code_is_checked_too() -> None:
    with pytest.raises(ConfigError, match=r"^control\.rate_hz=0 is outside \[1, 1000\]$"):
        ControlConfig(rate_hz=0)
    with pytest.raises(ConfigError, match=r"^sim\.drive\.slip=1\.2 is outside \[0, 1\)$"):
        SimConfig(drive=DriveConfig(slip=1.2))
    with pytest.raises(ConfigError, match=r"^edge\.attempts=0 is outside \[1, 100\]$"):
        AgvConfig(edge=EdgeClientConfig(attempts=0))
    assert isinstance(ConfigError("x"), ValueError)  # callers that catch ValueError still do


def test_the_rule_kinds() -> None:
    url = HttpUrl()
    assert all(url.accepts(u) for u in ("", "http://edge:8080", "https://10.0.0.2/api"))
    bad_urls = ("edge:8080", "http://:80", "http://edge:99999", "ftp://edge", 8080)
    assert not any(url.accepts(u) for u in bad_urls)
    sign = OneOf((-1, 1))
    assert sign.accepts(-1) and not sign.accepts(0) and not sign.accepts(True)
    assert Range(0.0, lo_open=True).needs() == "> 0" and Range().needs() == "a finite number"
    assert not Range().accepts(math.inf) and not Range().accepts("1")


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("sim.onboard_camera.k=[0.1, 0.2]", "must hold 4 values, got 2"),
        ("sim.remote_camera.centre_mm=[0, 0, .nan]", "sim.remote_camera.centre_mm=nan must be"),
        ("sim.lights_mm=[[0, 0, x]]", "'sim.lights_mm[0][2]' must be float, got 'x'"),
        ("sim.onboard.horizon_bgr=[0, 0, 300]", "sim.onboard.horizon_bgr=300 is outside"),
        ("arm.motion=[{}, {}]", "must be a list of 4 mappings, one per ARM_JOINTS"),
        ("arm.motion=[{max_jerk_rad_s3: 0}, {}, {}, {}]", "arm.motion[0].max_jerk_rad_s3=0.0"),
        ("arm.yaw_servo.direction=0", "arm.yaw_servo.direction=0 must be one of -1, 1"),
        ("jetank.left_sign=0.5", "jetank.left_sign=0.5 must be one of -1.0, 1.0"),
    ],
)
def test_lists_and_choices_are_checked_element_by_element(setting: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("(", r"\(")):
        apply_overrides(AgvConfig(), [setting])


def test_arm_motion_becomes_joint_limits() -> None:
    setting = "arm.motion=[{max_velocity_rad_s: 2.5}, {}, {}, {max_jerk_rad_s3: 5}]"
    motion = apply_overrides(AgvConfig(), [setting]).arm.motion
    assert motion[0] == JointMotionLimits(2.5, 4.0, 20.0)
    assert motion[3] == JointMotionLimits(1.5, 4.0, 5.0)
    assert all(isinstance(m, JointMotionLimits) for m in motion)
