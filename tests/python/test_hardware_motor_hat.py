"""The JETANK motor driver against a fake SMBus that records every register write."""

from __future__ import annotations

import pytest

from agv.hardware.jetank.motor_hat import MotorChannels, MotorHat
from agv.hardware.jetank.pca9685 import PCA9685, prescale_for

ADDRESS = 0x60


class FakeSMBus:
    """A register file per address; writes are recorded in order as (address, register, value)."""

    def __init__(self) -> None:
        self.registers: dict[tuple[int, int], int] = {}
        self.writes: list[tuple[int, int, int]] = []

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None:
        assert 0 <= value <= 0xFF, f"byte {value} out of range"
        self.writes.append((i2c_addr, register, value))
        self.registers[(i2c_addr, register)] = value

    def read_byte_data(self, i2c_addr: int, register: int) -> int:
        return self.registers.get((i2c_addr, register), 0)


def channel_writes(channel: int, on: int, off: int) -> list[tuple[int, int, int]]:
    base = 0x06 + 4 * channel
    return [
        (ADDRESS, base, on & 0xFF),
        (ADDRESS, base + 1, on >> 8),
        (ADDRESS, base + 2, off & 0xFF),
        (ADDRESS, base + 3, off >> 8),
    ]


def make_hat() -> tuple[FakeSMBus, MotorHat]:
    bus = FakeSMBus()
    pwm = PCA9685(bus, ADDRESS, sleep_s=lambda _s: None)
    pwm.reset(1600.0)
    bus.writes.clear()
    return bus, MotorHat(pwm, MotorChannels(1, 0), MotorChannels(2, 3))


def test_reset_writes_the_start_up_sequence_of_the_data_sheet() -> None:
    bus = FakeSMBus()
    PCA9685(bus, ADDRESS, sleep_s=lambda _s: None).reset(1600.0)
    assert bus.writes == [
        (ADDRESS, 0xFA, 0), (ADDRESS, 0xFB, 0), (ADDRESS, 0xFC, 0), (ADDRESS, 0xFD, 0),
        (ADDRESS, 0x01, 0x04),  # MODE2: totem-pole outputs
        (ADDRESS, 0x00, 0x01),  # MODE1: ALLCALL, awake
        (ADDRESS, 0x00, 0x01),  # clear SLEEP
        (ADDRESS, 0x00, 0x11),  # sleep to write the prescaler
        (ADDRESS, 0xFE, 3),  # 25 MHz / (4096 * 1600 Hz) - 1 = 2.81 -> 3
        (ADDRESS, 0x00, 0x01),
        (ADDRESS, 0x00, 0x81),  # restart
    ]  # fmt: skip


@pytest.mark.parametrize(("frequency_hz", "prescale"), [(1600.0, 3), (50.0, 121), (1000.0, 5)])
def test_prescale_matches_equation_1(frequency_hz: float, prescale: int) -> None:
    assert prescale_for(frequency_hz) == prescale


def test_forward_and_reverse_put_the_duty_on_the_waveshare_channel_pairs() -> None:
    bus, hat = make_hat()
    hat.set(0.5, -1.0)
    assert bus.writes == (
        channel_writes(0, 0, 0x1000)  # left IN_B full off
        + channel_writes(1, 0, 2048)  # left IN_A at half duty
        + channel_writes(2, 0, 0x1000)  # right IN_A full off
        + channel_writes(3, 0x1000, 0)  # right IN_B full on
    )


def test_commands_are_clamped_and_stop_releases_all_four_channels() -> None:
    bus, hat = make_hat()
    hat.set(3.0, 0.0)
    assert bus.writes[4:8] == channel_writes(1, 0x1000, 0)
    bus.writes.clear()
    hat.stop()
    off = [w for ch in (1, 0, 2, 3) for w in channel_writes(ch, 0, 0x1000)]
    assert bus.writes == off


def test_sign_flips_a_motor_mounted_backwards() -> None:
    bus = FakeSMBus()
    hat = MotorHat(PCA9685(bus, ADDRESS), MotorChannels(1, 0, sign=-1.0), MotorChannels(2, 3))
    hat.set(0.25, 0.0)
    assert bus.writes[:8] == channel_writes(1, 0, 0x1000) + channel_writes(0, 0, 1024)


def test_bad_values_raise_errors_that_name_them() -> None:
    _, hat = make_hat()
    with pytest.raises(ValueError, match="nan"):
        hat.set(float("nan"), 0.0)
    with pytest.raises(ValueError, match="channel 16"):
        PCA9685(FakeSMBus(), ADDRESS).set_pwm(16, 0, 0)
    with pytest.raises(ValueError, match="2000"):
        prescale_for(2000.0)


def test_trim_scales_one_track_and_a_config_outside_its_range_is_refused() -> None:
    from agv.config import AgvConfig, ConfigError, apply_overrides
    from agv.hardware.jetank.backend import open_motor_hat
    from agv.hardware.jetank.fake_i2c import FakeI2CBus

    bus = FakeI2CBus()
    config = apply_overrides(AgvConfig(), ["jetank.right_trim=0.9"])
    hat = open_motor_hat(config.jetank, bus=bus)
    hat.set(1.0, -0.5)
    assert bus.duty(ADDRESS, 1) == 1.0 and bus.duty(ADDRESS, 0) == 0.0  # left: untrimmed
    assert bus.duty(ADDRESS, 3) == pytest.approx(0.45, abs=1e-3)  # right reverse: 0.5 x 0.9
    with pytest.raises(ConfigError, match="jetank.left_trim"):
        apply_overrides(AgvConfig(), ["jetank.left_trim=1.2"])
