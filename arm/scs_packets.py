"""Feetech SCS/STS serial bus servo packets, encoded and decoded here (pure functions, no I/O).

Source: Feetech's "Serial Bus Servo Communication Protocol" manual (instruction packet
FF FF ID LEN INSTR PARAMS CHECKSUM, LEN = params + 2, CHECKSUM = ~(ID + LEN + INSTR + params) & FF;
status packet FF FF ID LEN ERROR PARAMS CHECKSUM), and Feetech's SCServo library as Waveshare
ships it (SCSCtrl/TTLServo.py in waveshare/JETANK: protocol_end = 1 for SCS servos; SCS.cpp
Host2SCS: End = 1 sends the high byte first). SCS servos such as the JETANK's SC15 are
big-endian on the wire; STS/SMS servos little-endian. Register map of SCSCL.h (SCS series).
The bus that sends and receives these packets is arm/scservo.py.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum, IntEnum

__all__ = [
    "BROADCAST_ID",
    "ERROR_BITS",
    "HEADER",
    "MAX_SERVO_ID",
    "EchoError",
    "Endian",
    "Instruction",
    "PacketError",
    "Register",
    "ScsError",
    "ServoStatusError",
    "ServoTimeoutError",
    "StatusPacket",
    "action_packet",
    "check_servo_id",
    "checksum",
    "decode_status",
    "decode_word",
    "encode_packet",
    "encode_word",
    "ping_packet",
    "position_params",
    "read_packet",
    "sync_write_packet",
    "write_packet",
]

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
MAX_SERVO_ID = 0xFD


class Instruction(IntEnum):
    """Instruction codes."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    SYNC_WRITE = 0x83


class Register(IntEnum):
    """Memory table addresses of the SCS series (SCSCL.h)."""

    TORQUE_ENABLE = 0x28
    GOAL_POSITION = 0x2A
    GOAL_TIME = 0x2C
    GOAL_SPEED = 0x2E
    LOCK = 0x30
    PRESENT_POSITION = 0x38
    PRESENT_SPEED = 0x3A
    PRESENT_LOAD = 0x3C
    PRESENT_VOLTAGE = 0x3E
    PRESENT_TEMPERATURE = 0x3F
    MOVING = 0x42


class Endian(Enum):
    """Byte order of 2-byte values: SCS series big-endian, STS/SMS series little-endian."""

    BIG = "big"
    LITTLE = "little"


#: Status error bits named in the SCS15 manual; other bits are reported by number.
ERROR_BITS = {0: "input voltage", 2: "overheat", 5: "overload"}


class ScsError(Exception):
    """Base of the servo bus errors."""


class PacketError(ScsError):
    """A status packet is malformed: bad header, length, checksum or servo id."""


class ServoTimeoutError(ScsError, TimeoutError):
    """A servo did not answer (in full) within the port's timeout."""


class EchoError(ScsError):
    """The bytes read back after a write (a half-duplex bus's echo) are not the bytes sent."""

    def __init__(self, expected: bytes, received: bytes) -> None:
        self.expected = expected
        self.received = received
        short = len(received) < len(expected)
        super().__init__(
            f"echo of the {len(expected)} bytes sent: expected {expected.hex(' ')}, received "
            f"{received.hex(' ') if received else 'nothing'}"
            + (f" (timed out after {len(received)} of {len(expected)} bytes)" if short else "")
        )


class ServoStatusError(ScsError):
    """A servo answered with error bits set in its status byte."""

    def __init__(self, servo_id: int, error: int) -> None:
        self.servo_id = servo_id
        self.error = error
        names = [ERROR_BITS.get(bit, f"bit {bit}") for bit in range(8) if error >> bit & 1]
        super().__init__(f"servo {servo_id} reports error 0x{error:02X} ({', '.join(names)})")


def checksum(body: bytes | Sequence[int]) -> int:
    """~(sum of ID, LEN, INSTR/ERROR and params) & 0xFF."""
    return ~sum(body) & 0xFF


def check_servo_id(servo_id: int, allow_broadcast: bool = True) -> None:
    """Raise ValueError unless servo_id is 0..MAX_SERVO_ID (or BROADCAST_ID when allowed)."""
    top = BROADCAST_ID if allow_broadcast else MAX_SERVO_ID
    if not 0 <= servo_id <= top:
        raise ValueError(f"servo_id = {servo_id} must be in 0..{top}")


def encode_packet(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """An instruction packet: FF FF ID LEN INSTR PARAMS CHECKSUM."""
    check_servo_id(servo_id)
    if len(params) > 250:
        raise ValueError(f"{len(params)} parameter bytes: at most 250 fit in one packet")
    body = bytes([servo_id, len(params) + 2, instruction]) + bytes(params)
    return HEADER + body + bytes([checksum(body)])


def encode_word(value: int, endian: Endian) -> bytes:
    """A 2-byte value in the servo's byte order."""
    if not 0 <= value <= 0xFFFF:
        raise ValueError(f"value = {value} must fit in two bytes (0..65535)")
    return int(value).to_bytes(2, endian.value)


def decode_word(data: bytes, endian: Endian) -> int:
    """A 2-byte value from the servo's byte order."""
    if len(data) != 2:
        raise ValueError(f"{len(data)} bytes: a word is 2")
    return int.from_bytes(data, endian.value)


def position_params(count: int, time_ms: int, speed: int, endian: Endian) -> bytes:
    """The 6 bytes written at GOAL_POSITION: position, time, speed."""
    return encode_word(count, endian) + encode_word(time_ms, endian) + encode_word(speed, endian)


def ping_packet(servo_id: int) -> bytes:
    """PING: ask a servo for its status."""
    return encode_packet(servo_id, Instruction.PING)


def read_packet(servo_id: int, address: int, length: int) -> bytes:
    """READ: length bytes from address."""
    return encode_packet(servo_id, Instruction.READ, bytes([address, length]))


def write_packet(servo_id: int, address: int, data: bytes, registered: bool = False) -> bytes:
    """WRITE (or REG_WRITE, applied on ACTION): data at address."""
    instruction = Instruction.REG_WRITE if registered else Instruction.WRITE
    return encode_packet(servo_id, instruction, bytes([address]) + bytes(data))


def action_packet(servo_id: int = BROADCAST_ID) -> bytes:
    """ACTION: apply the registered writes."""
    return encode_packet(servo_id, Instruction.ACTION)


def sync_write_packet(address: int, data_by_id: Mapping[int, bytes]) -> bytes:
    """SYNC_WRITE (broadcast, no reply): the same address, each servo its own bytes."""
    lengths = {len(d) for d in data_by_id.values()}
    if len(lengths) != 1:
        raise ValueError(
            f"sync write needs data of one length for every servo, got {sorted(lengths)}"
        )
    params = bytearray([address, lengths.pop()])
    for servo_id, data in data_by_id.items():
        check_servo_id(servo_id, allow_broadcast=False)
        params += bytes([servo_id]) + bytes(data)
    return encode_packet(BROADCAST_ID, Instruction.SYNC_WRITE, bytes(params))


@dataclass(frozen=True)
class StatusPacket:
    """A servo's answer: its id, error byte and parameters."""

    servo_id: int
    error: int
    params: bytes


def decode_status(packet: bytes) -> StatusPacket:
    """Parse exactly one status packet; raises PacketError naming what is wrong."""
    if len(packet) < 6:
        raise PacketError(f"status packet of {len(packet)} bytes: at least 6 expected")
    if packet[:2] != HEADER:
        raise PacketError(f"status packet header {packet[:2].hex(' ')}: expected ff ff")
    servo_id, length = packet[2], packet[3]
    if servo_id > MAX_SERVO_ID:
        raise PacketError(f"status packet from servo id {servo_id}: ids are 0..{MAX_SERVO_ID}")
    if length != len(packet) - 4:
        raise PacketError(
            f"status packet length field {length}, but {len(packet) - 4} bytes follow it"
        )
    expected = checksum(packet[2:-1])
    if packet[-1] != expected:
        raise PacketError(f"status packet checksum 0x{packet[-1]:02X}, computed 0x{expected:02X}")
    return StatusPacket(servo_id, packet[4], bytes(packet[5:-1]))
