"""SCServo protocol byte for byte against the examples of Feetech's protocol manual (section 1.3,
examples 1-7, as numbered by Feetech; the manual's examples use the STS little-endian order),
the SCS (big-endian) variants derived by hand, the bus over the fake port, corrupt replies and
timeouts, half-duplex echoes (echo=True and "auto"), and the angle <-> count mapping."""

import math
import time
from collections.abc import Callable

import pytest

import arm.scs_packets
import arm.scservo
from arm.fake_serial import FakeSerialPort
from arm.geometry import COUNTS_PER_RAD, ArmConfig, ServoChannel
from arm.scservo import (
    HEADER,
    EchoError,
    EchoSetting,
    Endian,
    PacketError,
    ScsBus,
    ServoStatusError,
    ServoTimeoutError,
    action_packet,
    checksum,
    decode_status,
    encode_packet,
    encode_word,
    ping_packet,
    position_params,
    read_packet,
    sync_write_packet,
    write_packet,
)
from arm.servo_arm import ServoArm
from arm.servo_mapping import ServoRangeError, angle_to_count, count_to_angle, joints_to_counts
from arm.trajectory import plan_joint_trajectory


def hexb(text: str) -> bytes:
    return bytes.fromhex(text)


# --- packets: the manual's examples -----------------------------------------------------------


def test_example_1_ping() -> None:
    assert ping_packet(1) == hexb("FF FF 01 02 01 FB")
    assert decode_status(hexb("FF FF 01 02 00 FC")).error == 0


def test_example_2_read_present_position() -> None:
    assert read_packet(1, 0x38, 2) == hexb("FF FF 01 04 02 38 02 BE")
    status = decode_status(hexb("FF FF 01 04 00 18 05 DD"))
    assert (status.servo_id, status.error, status.params) == (1, 0, hexb("18 05"))


def test_example_3_broadcast_write_id() -> None:
    assert write_packet(0xFE, 0x05, bytes([1])) == hexb("FF FF FE 04 03 05 01 F4")


def test_example_4_write_goal_position_little_endian() -> None:
    params = position_params(2048, 0, 1000, Endian.LITTLE)
    assert write_packet(1, 0x2A, params) == hexb("FF FF 01 09 03 2A 00 08 00 00 E8 03 D5")


def test_example_4_in_scs_byte_order() -> None:
    # The same move for an SCS servo: high byte first; the checksum is unchanged (same bytes).
    params = position_params(2048, 0, 1000, Endian.BIG)
    assert write_packet(1, 0x2A, params) == hexb("FF FF 01 09 03 2A 08 00 00 00 03 E8 D5")


def test_example_5_reg_write() -> None:
    params = position_params(2048, 0, 1000, Endian.LITTLE)
    packet = write_packet(1, 0x2A, params, registered=True)
    assert packet == hexb("FF FF 01 09 04 2A 00 08 00 00 E8 03 D4")


def test_example_6_action() -> None:
    assert action_packet() == hexb("FF FF FE 02 05 FA")


def test_example_7_sync_write() -> None:
    data = {sid: position_params(2048, 0, 1000, Endian.LITTLE) for sid in (1, 2, 3, 4)}
    expected = hexb(
        "FF FF FE 20 83 2A 06"
        " 01 00 08 00 00 E8 03 02 00 08 00 00 E8 03"
        " 03 00 08 00 00 E8 03 04 00 08 00 00 E8 03 58"
    )
    assert sync_write_packet(0x2A, data) == expected


def test_checksum_is_the_inverted_low_byte_of_the_sum() -> None:
    assert checksum([0x01, 0x04, 0x02, 0x38, 0x02]) == 0xBE
    assert checksum([0xFE, 0x02, 0x05]) == 0xFA
    assert checksum([0, 0]) == 0xFF


def test_encoding_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="servo_id = 255"):
        encode_packet(255, 1)
    with pytest.raises(ValueError, match="65536"):
        position_params(65536, 0, 0, Endian.BIG)
    with pytest.raises(ValueError, match="one length"):
        sync_write_packet(0x2A, {1: b"\x00\x01", 2: b"\x00"})


def test_scservo_re_exports_the_packet_module_as_the_same_objects() -> None:
    assert len(arm.scs_packets.__all__) == 25
    for name in arm.scs_packets.__all__:
        assert getattr(arm.scservo, name) is getattr(arm.scs_packets, name), name
    assert set(arm.scservo.__all__) - set(arm.scs_packets.__all__) == {
        "EchoSetting",
        "MAX_PENDING_ECHOES",
        "ScsBus",
        "SerialPort",
    }


# --- status packets that must be rejected -----------------------------------------------------


@pytest.mark.parametrize(
    ("packet", "message"),
    [
        ("FE FF 01 02 00 FC", "header fe ff"),
        ("FF FF 01 02 00 FD", r"checksum 0xFD, computed 0xFC"),
        ("FF FF 01 05 00 18 05 DD", "length field 5"),
        ("FF FF 01 02", "at least 6"),
        ("FF FF FE 02 00 FF", "servo id 254"),
    ],
)
def test_bad_status_packets(packet: str, message: str) -> None:
    with pytest.raises(PacketError, match=message):
        decode_status(hexb(packet))


# --- the bus over the fake port ---------------------------------------------------------------


def test_bus_sends_the_documented_bytes_and_reads_the_documented_reply() -> None:
    port = FakeSerialPort([1], endian=Endian.LITTLE)
    port.servos[1].poke(0x38, 0x0518)  # the manual's reply: 18 05 = 1304, low byte first
    bus = ScsBus(port, Endian.LITTLE)
    assert bus.read_position(1) == 1304
    assert port.packets[-1] == hexb("FF FF 01 04 02 38 02 BE")


def test_bus_round_trip_scs() -> None:
    port = FakeSerialPort()
    bus = ScsBus(port)
    assert bus.ping(3).error == 0
    bus.write_position(2, 700, time_ms=500)
    assert port.packets[-1] == hexb("FF FF 02 09 03 2A 02 BC 01 F4 00 00") + bytes(
        [checksum(hexb("02 09 03 2A 02 BC 01 F4 00 00"))]
    )
    assert bus.read_position(2) == 700
    assert port.position(2) == 700


def test_sync_write_and_registered_moves() -> None:
    port = FakeSerialPort()
    bus = ScsBus(port)
    bus.sync_write_positions({1: 100, 3: 900}, speed=300)
    assert (port.position(1), port.position(3), port.position(2)) == (100, 900, 512)
    bus.reg_write_position(4, 300)
    assert port.position(4) == 512
    bus.action()
    assert port.position(4) == 300
    assert port.in_waiting == 0  # broadcasts are not answered


def test_noise_before_the_reply_is_skipped() -> None:
    port = FakeSerialPort()
    port.noise_before_reply = hexb("00 13 FF 37")
    assert ScsBus(port).read_position(1) == 512


def test_silent_servo_times_out() -> None:
    port = FakeSerialPort()
    port.muted.add(5)
    with pytest.raises(ServoTimeoutError, match="servo 5"):
        ScsBus(port).ping(5)


def test_absent_servo_times_out() -> None:
    with pytest.raises(ServoTimeoutError, match="servo 9"):
        ScsBus(FakeSerialPort()).read_position(9)


def test_truncated_reply_times_out() -> None:
    port = FakeSerialPort()
    port.reply_filter = lambda reply: reply[:-2]
    with pytest.raises(ServoTimeoutError, match=r"status packet body \(2 of 4 bytes\)"):
        ScsBus(port).read_position(1)


def test_corrupt_reply_is_rejected() -> None:
    port = FakeSerialPort()
    port.reply_filter = lambda reply: reply[:-2] + bytes([reply[-2] ^ 0x01, reply[-1]])
    with pytest.raises(PacketError, match="checksum"):
        ScsBus(port).read_position(1)


def test_reply_with_the_wrong_length_is_rejected() -> None:
    port = FakeSerialPort()
    port.reply_filter = lambda reply: reply[:3] + bytes([reply[3] + 1]) + reply[4:]
    with pytest.raises(PacketError, match="status length 5, expected 4"):
        ScsBus(port).read_position(1)


def test_reply_from_another_servo_is_rejected() -> None:
    port = FakeSerialPort()

    def from_servo_2(reply: bytes) -> bytes:
        body = bytes([2]) + reply[3:-1]
        return reply[:2] + body + bytes([checksum(body)])

    port.reply_filter = from_servo_2
    with pytest.raises(PacketError, match="from servo 2, expected servo 1"):
        ScsBus(port).ping(1)


def test_servo_error_bits_raise() -> None:
    port = FakeSerialPort()
    port.servos[2].error = 0x20
    with pytest.raises(ServoStatusError, match="overload") as info:
        ScsBus(port).write_position(2, 600)
    assert info.value.error == 0x20


def test_fake_ignores_a_packet_with_a_bad_checksum() -> None:
    port = FakeSerialPort()
    port.write(hexb("FF FF 01 02 01 FA"))
    assert port.in_waiting == 0 and port.packets == []


# --- half-duplex echo ---------------------------------------------------------------------


def status_bytes(servo_id: int, error: int, params: bytes = b"") -> bytes:
    body = bytes([servo_id, len(params) + 2, error]) + params
    return HEADER + body + bytes([checksum(body)])


def test_a_status_packet_equals_its_instruction_only_when_error_is_the_code() -> None:
    # The claim behind echo="auto" (arm/scservo.py): a PING answered with error bit 0, or a
    # 2-byte READ answered with error bit 1 and the data 38 02, is byte for byte the request.
    assert status_bytes(1, 0x01) == ping_packet(1) == hexb("FF FF 01 02 01 FB")
    assert status_bytes(1, 0x02, hexb("38 02")) == read_packet(1, 0x38, 2)
    assert status_bytes(1, 0x00) != ping_packet(1)
    assert status_bytes(1, 0x00, hexb("38 02")) != read_packet(1, 0x38, 2)
    # WRITE acks are 2 bytes shorter in LEN than any WRITE, READs of n != 2 differ in LEN.
    for error in range(256):
        assert status_bytes(1, error) != write_packet(1, 0x28, b"")
        assert status_bytes(1, error, bytes(3)) != read_packet(1, 0x38, 3)


@pytest.mark.parametrize("echo", ["auto", True])
def test_echo_bus_ping_read_write_sync_write(echo: EchoSetting) -> None:
    port = FakeSerialPort(echo=True)
    bus = ScsBus(port, echo=echo)
    assert bus.ping(3).error == 0
    assert bus.echo_detected is True
    bus.write_position(2, 700, time_ms=500)
    assert bus.read_position(2) == 700
    bus.sync_write_positions({1: 100, 3: 900}, speed=300)
    assert port.in_waiting == 0  # the sync write's echo was read back
    assert bus.read(3, 0x38, 2) == encode_word(900, Endian.BIG)
    bus.reg_write_position(4, 300)
    bus.action()
    assert (port.position(1), port.position(3), port.position(4)) == (100, 900, 300)
    assert port.packets == [
        hexb("FF FF 03 02 01 F9"),
        write_packet(2, 0x2A, position_params(700, 500, 0, Endian.BIG)),
        hexb("FF FF 02 04 02 38 02 BD"),
        sync_write_packet(
            0x2A, {i: position_params(c, 0, 300, Endian.BIG) for i, c in {1: 100, 3: 900}.items()}
        ),
        read_packet(3, 0x38, 2),
        write_packet(4, 0x2A, position_params(300, 0, 0, Endian.BIG), registered=True),
        hexb("FF FF FE 02 05 FA"),
    ]
    assert port.in_waiting == 0 and port.short_reads == 0


@pytest.mark.parametrize(("echo", "ping_first"), [("auto", False), ("auto", True), (True, False)])
def test_sync_writes_with_late_echoes_then_a_read(echo: EchoSetting, ping_first: bool) -> None:
    # late_arrival: each echo is still in flight when the next packet's reset_input_buffer()
    # runs, so all of them reach the host ahead of the read's echo and reply.
    port = FakeSerialPort(echo=True)
    port.late_arrival = True
    bus = ScsBus(port, echo=echo)
    if ping_first:
        bus.ping(1)
    for count in (300, 400, 500):
        bus.sync_write_positions({1: count, 2: 1023 - count})
    assert bus.read_position(1) == 500
    assert bus.read_position(2) == 523
    assert port.in_waiting == 0 and bus.echo_detected is True


def flip_byte(index: int) -> Callable[[bytes], bytes]:
    return lambda data: data[:index] + bytes([data[index] ^ 0x01]) + data[index + 1 :]


def test_corrupted_echo_raises_echo_error_naming_both() -> None:
    port = FakeSerialPort(echo=True)
    port.echo_filter = flip_byte(4)
    with pytest.raises(EchoError, match="expected ff ff 01 02 01 fb, received ff ff 01 02 00 fb$"):
        ScsBus(port, echo=True).ping(1)


def test_corrupted_sync_write_echo_raises_after_auto_found_the_echo() -> None:
    port = FakeSerialPort(echo=True)
    bus = ScsBus(port)
    bus.ping(1)
    port.echo_filter = lambda data: data[:-1]
    with pytest.raises(
        EchoError, match=r"received ff ff fe .* \(timed out after 14 of 15 bytes\)"
    ) as info:
        bus.sync_write_positions({1: 100})
    assert info.value.expected == sync_write_packet(
        0x2A, {1: position_params(100, 0, 0, Endian.BIG)}
    )


def test_echo_true_on_a_bus_without_echo_names_what_came_instead() -> None:
    port = FakeSerialPort()
    with pytest.raises(EchoError, match="expected ff ff 01 02 01 fb, received ff ff 01 02 00 fc$"):
        ScsBus(port, echo=True).ping(1)  # the answer, read as the echo
    port.muted.add(1)
    with pytest.raises(EchoError, match=r"received nothing \(timed out after 0 of 6 bytes\)"):
        ScsBus(port, echo=True).ping(1)


def test_auto_without_echo_learns_that_and_waits_for_nothing() -> None:
    port = FakeSerialPort()
    bus = ScsBus(port)
    assert bus.echo_detected is None
    bus.sync_write_positions({1: 100})
    bus.action()
    assert port.short_reads == 0  # broadcasts are not waited for
    assert bus.read_position(1) == 100
    assert bus.echo_detected is False
    port.servos[1].error = 0x01  # the answer now equals the PING: no echo, so it is the answer
    with pytest.raises(ServoStatusError, match="input voltage"):
        bus.ping(1)


def test_auto_before_detection_takes_an_answer_equal_to_the_ping_for_its_echo() -> None:
    port = FakeSerialPort()
    port.servos[1].error = 0x01
    with pytest.raises(ServoTimeoutError, match="taken for its echo.*use echo=False"):
        ScsBus(port).ping(1)
    with pytest.raises(ServoStatusError, match="input voltage"):
        ScsBus(port, echo=False).ping(1)


def test_auto_with_echo_reads_an_answer_equal_to_the_ping_after_the_echo() -> None:
    port = FakeSerialPort(echo=True)
    port.servos[1].error = 0x01
    bus = ScsBus(port)
    with pytest.raises(ServoStatusError, match="input voltage"):
        bus.ping(1)
    assert bus.echo_detected is True


def test_echo_false_reads_the_echo_as_the_reply() -> None:
    # Today's reader, unchanged: the echo of a READ passes for a status packet whose error
    # byte is the READ code 0x02, and the servo's real answer is left unread.
    port = FakeSerialPort(echo=True)
    with pytest.raises(ServoStatusError, match=r"servo 1 reports error 0x02 \(bit 1\)"):
        ScsBus(port, echo=False).read_position(1)
    assert port.read(8) == status_bytes(1, 0, encode_word(512, Endian.BIG))


@pytest.mark.parametrize("echo", ["yes", 1, None])
def test_bad_echo_settings_are_rejected(echo: object) -> None:
    with pytest.raises(ValueError, match=f"echo = {echo!r} must be True, False or 'auto'"):
        ScsBus(FakeSerialPort(), echo=echo)  # type: ignore[arg-type]


TIMEOUT_S = 0.1
MARGIN_S = 0.09  # less than one more timeout


@pytest.mark.parametrize(
    ("echo", "port_echo", "error"),
    [
        ("auto", True, ServoTimeoutError),
        ("auto", False, ServoTimeoutError),
        (True, True, ServoTimeoutError),
        (True, False, EchoError),
    ],
)
def test_a_silent_servo_costs_one_timeout(
    echo: EchoSetting, port_echo: bool, error: type[Exception]
) -> None:
    port = FakeSerialPort(echo=port_echo)
    port.timeout = TIMEOUT_S
    port.block_on_timeout = True
    port.muted.add(2)
    bus = ScsBus(port, echo=echo)
    start = time.monotonic()
    with pytest.raises(error, match="servo 2|ff ff 02"):
        bus.read_position(2)
    elapsed = time.monotonic() - start
    assert port.short_reads == 1
    assert TIMEOUT_S <= elapsed < TIMEOUT_S + MARGIN_S


@pytest.mark.parametrize("port_echo", [True, False])
def test_auto_broadcasts_before_detection_do_not_wait(port_echo: bool) -> None:
    port = FakeSerialPort(echo=port_echo)
    port.timeout = TIMEOUT_S
    port.block_on_timeout = True
    bus = ScsBus(port)
    start = time.monotonic()
    for count in (100, 200, 300):
        bus.sync_write_positions({1: count, 2: count})
    assert time.monotonic() - start < MARGIN_S
    assert port.short_reads == 0
    assert bus.read_position(2) == 300


# --- angles <-> counts ------------------------------------------------------------------------


def test_waveshare_mapping_512_plus_850_per_180_degrees() -> None:
    channel = ServoChannel(servo_id=1, direction=1, angle_at_center_rad=0.0)
    assert angle_to_count(channel, 0.0) == 512
    assert angle_to_count(channel, math.radians(90.0)) == 512 + 425
    assert angle_to_count(channel, math.radians(-90.0)) == 512 - 425
    reversed_ = ServoChannel(servo_id=3, direction=-1, angle_at_center_rad=-math.pi / 2)
    assert angle_to_count(reversed_, 0.0) == 512 - 425
    assert count_to_angle(reversed_, 87) == pytest.approx(0.0)


def test_out_of_range_angle_is_an_error_not_a_clamp() -> None:
    channel = ServoChannel(servo_id=1, direction=1, angle_at_center_rad=0.0)
    with pytest.raises(
        ServoRangeError, match="servo 1: angle 2.0000 rad maps to count 1053"
    ) as info:
        angle_to_count(channel, 2.0)
    assert info.value.count == pytest.approx(512 + 850 / math.pi * 2.0)


@pytest.mark.parametrize("angle_rad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_angle_is_a_range_error_naming_it(angle_rad: float) -> None:
    channel = ServoChannel(servo_id=2, direction=1, angle_at_center_rad=0.0)
    with pytest.raises(ServoRangeError, match=f"servo 2: angle {angle_rad:.4f} rad"):
        angle_to_count(channel, angle_rad)


def test_joint_limits_of_the_config_fit_the_servo_range() -> None:
    config = ArmConfig()
    g = config.geometry
    channels = config.servo_channels()
    for name, limits in (("yaw", g.yaw), ("shoulder", g.shoulder), ("elbow", g.elbow)):
        for angle in (limits.min_rad, limits.max_rad):
            assert 0 <= angle_to_count(channels[name], angle) <= 1023


def test_stow_pose_gives_the_demos_servo_counts() -> None:
    # selection_robot.ipynb: servoAngleCtrl(1, 5, -1), (2, 50, -1), (3, 50, -1); TTLServo.py
    # computes 512 + int((850 / 180) x angle x direction). We round where it truncates: +-1.
    def waveshare(angle_deg: float, direction: int) -> int:
        return 512 + int(850 / 180 * angle_deg * direction)

    config = ArmConfig()
    counts = joints_to_counts(config.servo_channels(), config.stow_rad)
    assert counts[1] == pytest.approx(waveshare(5, -1), abs=1)
    assert counts[2] == pytest.approx(waveshare(50, -1), abs=1)
    assert counts[3] == pytest.approx(waveshare(50, -1), abs=1)


def test_joints_to_counts_by_servo_id() -> None:
    config = ArmConfig()
    counts = joints_to_counts(config.servo_channels(), [0.0, math.pi / 2, -math.pi / 2, 0.0])
    assert counts == {1: 512, 2: 512, 3: 512, 4: 512}


# --- the arm on the bus -----------------------------------------------------------------------


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0
        self.sleeps: list[float] = []

    def monotonic(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.sleeps.append(dt)
        self.t += dt


def test_servo_arm_follows_a_trajectory_at_its_rate() -> None:
    port = FakeSerialPort()
    clock = FakeClock()
    arm = ServoArm(ScsBus(port), ArmConfig(), sleep=clock.sleep, monotonic=clock.monotonic)
    start = [0.0, math.pi / 2, -math.pi / 2, 0.0]
    target = [0.3, 1.2, -1.0, math.radians(10.0)]
    traj = plan_joint_trajectory(start, target, ArmConfig().motion, dt_s=0.02)
    arm.follow(traj)
    sync_writes = [p for p in port.packets if p[4] == 0x83]
    assert len(sync_writes) == len(traj.times_s)
    assert clock.t == pytest.approx(traj.times_s[-1])
    assert arm.joint_positions_rad() == pytest.approx(target[:3], abs=1.0 / COUNTS_PER_RAD)
    assert port.position(4) == angle_to_count(ArmConfig().gripper_servo, target[3])


def test_servo_arm_checks_the_whole_trajectory_before_moving() -> None:
    port = FakeSerialPort()
    arm = ServoArm(ScsBus(port), ArmConfig(), sleep=lambda _: None)
    traj = plan_joint_trajectory([0.0, 1.5, -1.5], [0.0, 1.5, 1.5], ArmConfig().motion[:3])
    with pytest.raises(ServoRangeError, match="servo 3"):
        arm.follow(traj)
    assert port.packets == []


def test_servo_arm_gripper_camera_and_relax() -> None:
    port = FakeSerialPort()
    arm = ServoArm(ScsBus(port), ArmConfig())
    arm.set_gripper(closed=True)
    assert port.position(4) == angle_to_count(
        ArmConfig().gripper_servo, ArmConfig().gripper_closed_rad
    )
    arm.set_camera_tilt(math.radians(-20.0))
    assert port.position(5) == 512 - round(20 * 850 / 180)
    for sid in (1, 2, 3, 4, 5):
        arm.bus.set_torque(sid, True)
    assert all(port.servos[sid].memory[0x28] == 1 for sid in (1, 2, 3, 4, 5))
    arm.relax()
    assert all(port.servos[sid].memory[0x28] == 0 for sid in (1, 2, 3, 4, 5))
