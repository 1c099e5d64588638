"""Feetech SCS/STS servos on one serial bus: one instruction packet, one status packet back.

Source: Feetech's "Serial Bus Servo Communication Protocol" manual (a servo answers every
instruction addressed to it with a status packet; broadcasts get no answer). The packets
themselves are arm/scs_packets.py's, re-exported here so that arm.scservo offers the whole API.

Half-duplex echo: on a one-wire bus whose adapter ties TX to RX (many USB-TTL adapters, some
Waveshare driver boards) the host reads back every byte it sends before the servo answers.
ScsBus(echo=...) handles it: True reads the echo back after each write and raises EchoError
when it differs; False expects none (the bus as it always was); "auto" (the default) finds out:
see ScsBus.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Literal, Protocol

from arm.scs_packets import (
    BROADCAST_ID,
    ERROR_BITS,
    HEADER,
    MAX_SERVO_ID,
    EchoError,
    Endian,
    Instruction,
    PacketError,
    Register,
    ScsError,
    ServoStatusError,
    ServoTimeoutError,
    StatusPacket,
    action_packet,
    check_servo_id,
    checksum,
    decode_status,
    decode_word,
    encode_packet,
    encode_word,
    ping_packet,
    position_params,
    read_packet,
    sync_write_packet,
    write_packet,
)

__all__ = [
    "BROADCAST_ID",
    "ERROR_BITS",
    "HEADER",
    "MAX_PENDING_ECHOES",
    "MAX_SERVO_ID",
    "EchoError",
    "EchoSetting",
    "Endian",
    "Instruction",
    "PacketError",
    "Register",
    "ScsBus",
    "ScsError",
    "SerialPort",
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

#: ScsBus's echo setting: True, False or "auto" (detect it).
EchoSetting = Literal["auto"] | bool


class SerialPort(Protocol):
    """The part of pyserial's Serial the bus uses (read returns fewer bytes on timeout)."""

    def write(self, data: bytes) -> int | None:
        """Send bytes."""

    def read(self, size: int = 1) -> bytes:
        """Receive up to size bytes, waiting at most the port's timeout."""

    def reset_input_buffer(self) -> None:
        """Drop bytes received so far."""


#: How many unanswered (broadcast) packets "auto" remembers as possible late echoes.
MAX_PENDING_ECHOES = 8

# Can a status packet be mistaken for the echo of the instruction that asked for it?
# Mostly not, but not never: the status packet's 5th byte is the error field where the
# instruction packet has its code, and the checksum covers the same bytes, so the two are
# identical exactly when error == instruction code and the parameters coincide. With the
# packet functions of arm.scs_packets: ping_packet(1) == FF FF 01 02 01 FB is also servo 1's
# answer with error bit 0 (input voltage), and read_packet(1, 0x38, 2) == FF FF 01 04 02 38 02
# BE is also the answer to it with error bit 1 and data 38 02 (tests/python/test_scservo.py
# checks both).
# WRITE/REG_WRITE acks never match (LEN 2 against at least 3), nor READs of other lengths (LEN
# differs), nor broadcasts (no servo has id FE). So "auto" discards at most one frame equal to
# the packet sent, and only before the reply; until the bus has shown whether it echoes, such
# an answer reads as a timeout, whose message says so.
_AMBIGUOUS_ECHO_NOTE = (
    "; a frame equal to the packet sent was taken for its echo (echo='auto'): if this bus "
    "does not echo, that frame was the servo's answer with error bits set (use echo=False)"
)


class ScsBus:
    """Servos on one serial bus: ping, read, write, positions (one transaction at a time).

    echo: True = the bus echoes every byte sent (half-duplex, TX tied to RX): each write is read
    back, bounded by the port's timeout, and EchoError raised when the bytes differ. False = no
    echo. "auto" = frames equal to the packet just sent are discarded as its echo before the
    reply is read; the first answered transaction shows whether the bus echoes, and from then on
    the bus behaves as True or False (echo_detected). Broadcasts (no reply) sent before that are
    not waited for: their echoes, when late, are discarded by the next transaction's reader.
    """

    def __init__(
        self,
        port: SerialPort,
        endian: Endian = Endian.BIG,
        max_noise_bytes: int = 16,
        echo: EchoSetting = "auto",
    ):
        if not (echo is True or echo is False or echo == "auto"):
            raise ValueError(f"echo = {echo!r} must be True, False or 'auto'")
        self.port = port
        self.endian = endian
        self.max_noise_bytes = max_noise_bytes
        self.echo = echo
        self._echo_detected: bool | None = None
        self._pending_echoes: deque[bytes] = deque(maxlen=MAX_PENDING_ECHOES)

    @property
    def echo_detected(self) -> bool | None:
        """Whether the bus echoes: the setting, or for "auto" what it found (None: not yet)."""
        return self._echo_detected if self.echo == "auto" else bool(self.echo)

    def ping(self, servo_id: int) -> StatusPacket:
        """Ask a servo for its status; raises ServoTimeoutError when it does not answer."""
        check_servo_id(servo_id, allow_broadcast=False)
        return self._transact(ping_packet(servo_id), servo_id, 0)

    def read(self, servo_id: int, address: int, length: int) -> bytes:
        """Read length bytes of a servo's memory table from address."""
        check_servo_id(servo_id, allow_broadcast=False)
        return self._transact(read_packet(servo_id, address, length), servo_id, length).params

    def read_word(self, servo_id: int, address: int) -> int:
        """Read a 2-byte value in the servo's byte order."""
        return decode_word(self.read(servo_id, address, 2), self.endian)

    def write(self, servo_id: int, address: int, data: bytes, registered: bool = False) -> None:
        """Write data at address (REG_WRITE when registered); waits for the ack unless broadcast."""
        packet = write_packet(servo_id, address, data, registered)
        if servo_id == BROADCAST_ID:
            self._send_unanswered(packet)
            return
        self._transact(packet, servo_id, 0)

    def write_position(self, servo_id: int, count: int, time_ms: int = 0, speed: int = 0) -> None:
        """Move a servo to count, in time_ms or at speed (0 = the servo's fastest)."""
        self.write(
            servo_id, Register.GOAL_POSITION, position_params(count, time_ms, speed, self.endian)
        )

    def reg_write_position(
        self, servo_id: int, count: int, time_ms: int = 0, speed: int = 0
    ) -> None:
        """Register a move that starts on action()."""
        params = position_params(count, time_ms, speed, self.endian)
        self.write(servo_id, Register.GOAL_POSITION, params, registered=True)

    def action(self) -> None:
        """Start every registered move at once (broadcast, no reply)."""
        self._send_unanswered(action_packet())

    def read_position(self, servo_id: int) -> int:
        """The servo's present position, in counts."""
        return self.read_word(servo_id, Register.PRESENT_POSITION)

    def sync_write_positions(
        self, counts: Mapping[int, int], time_ms: int = 0, speed: int = 0
    ) -> None:
        """Move several servos with one broadcast packet (no reply)."""
        data = {sid: position_params(c, time_ms, speed, self.endian) for sid, c in counts.items()}
        self._send_unanswered(sync_write_packet(Register.GOAL_POSITION, data))

    def set_torque(self, servo_id: int, enabled: bool) -> None:
        """Enable or release a servo's torque."""
        self.write(servo_id, Register.TORQUE_ENABLE, bytes([1 if enabled else 0]))

    def _send(self, packet: bytes) -> None:
        """Write a packet; when the bus is known to echo, read the echo back and check it."""
        self.port.reset_input_buffer()
        self.port.write(packet)
        if self.echo_detected:
            echo = bytes(self.port.read(len(packet)))
            if echo != packet:
                raise EchoError(packet, echo)

    def _send_unanswered(self, packet: bytes) -> None:
        """Send a broadcast; "auto", still unsure of the echo, remembers it as a possible echo."""
        self._send(packet)
        if self.echo_detected is None:
            self._pending_echoes.append(packet)

    def _transact(self, packet: bytes, servo_id: int, n_params: int) -> StatusPacket:
        self._send(packet)
        if self.echo_detected is None:
            status = self._receive_detecting_echo(packet, servo_id, n_params)
        else:
            status = self._receive(servo_id, n_params)
        if status.error:
            raise ServoStatusError(servo_id, status.error)
        return status

    def _receive_detecting_echo(self, packet: bytes, servo_id: int, n_params: int) -> StatusPacket:
        """The reply after the echoes that may precede it; learns whether the bus echoes."""
        echoes = [*self._pending_echoes, packet]
        self._pending_echoes.clear()
        try:
            status = self._receive(servo_id, n_params, echoes)
        except ServoTimeoutError as error:
            if echoes:  # the packet's own echo (always the last one) was not seen
                raise
            raise ServoTimeoutError(f"{error}{_AMBIGUOUS_ECHO_NOTE}") from error
        self._echo_detected = not echoes
        return status

    def _read_exact(self, n: int, servo_id: int, what: str) -> bytes:
        data = self.port.read(n)
        if len(data) != n:
            raise ServoTimeoutError(
                f"servo {servo_id}: timed out waiting for {what} ({len(data)} of {n} bytes)"
            )
        return bytes(data)

    def _find_header(self, servo_id: int) -> int:
        """Skip noise up to the header FF FF; returns the id byte that follows it."""
        run = 0  # consecutive FF bytes seen
        for _ in range(self.max_noise_bytes + 3):
            byte = self._read_exact(1, servo_id, "the status packet header")[0]
            if byte != 0xFF and run >= 2:
                return byte
            run = run + 1 if byte == 0xFF else 0
        raise PacketError(
            f"servo {servo_id}: no status packet header in {self.max_noise_bytes} bytes"
        )

    def _receive(
        self, servo_id: int, n_params: int, echoes: list[bytes] | None = None
    ) -> StatusPacket:
        """The status packet; whole frames equal to one of echoes (in order) are skipped first.

        Each skipped echo is removed from the list with those before it, so each is skipped at
        most once and the loop ends; without echoes this is the plain reader.
        """
        echoes = [] if echoes is None else echoes
        while True:
            reply_id = self._find_header(servo_id)
            length = self._read_exact(1, servo_id, "the length byte")[0]
            head = HEADER + bytes([reply_id, length])
            rest = None
            if any(echo[:4] == head for echo in echoes):
                rest = self._read_exact(length, servo_id, "the status packet body")
                if head + rest in echoes:
                    del echoes[: echoes.index(head + rest) + 1]
                    continue
            return self._status(servo_id, n_params, head, rest)

    def _status(
        self, servo_id: int, n_params: int, head: bytes, rest: bytes | None
    ) -> StatusPacket:
        """Check and decode a status packet from its first 4 bytes (and the rest, if read)."""
        length = head[3]
        if length != n_params + 2:
            raise PacketError(
                f"servo {servo_id}: status length {length}, expected {n_params + 2} for {n_params} "
                "parameter bytes"
            )
        if rest is None:
            rest = self._read_exact(length, servo_id, "the status packet body")
        status = decode_status(head + rest)
        if status.servo_id != servo_id:
            raise PacketError(
                f"status packet from servo {status.servo_id}, expected servo {servo_id}"
            )
        return status
