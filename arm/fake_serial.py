"""A fake serial port with Feetech SCS/STS servos behind it, speaking the real protocol bytes.

It parses instruction packets (arm/scs_packets.py's format, Feetech's protocol manual), keeps a
memory table per servo, answers with real status packets and moves a servo to its goal at once.
Faults for tests: muted servos, a reply filter that corrupts bytes, noise before replies,
error bits in the status byte. Packets with a bad checksum are ignored, as real servos do.
Half-duplex adapters: echo=True puts every written byte in the read buffer before the servos'
reply (echo_filter corrupts it), late_arrival keeps bytes in flight past reset_input_buffer()
until the host reads, and block_on_timeout makes a short read wait the timeout, as pyserial does.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

from arm.scs_packets import (
    BROADCAST_ID,
    HEADER,
    Endian,
    Instruction,
    Register,
    checksum,
    decode_word,
    encode_word,
)


class FakeServo:
    """One servo: a 256-byte memory table and its registered (REG_WRITE) write."""

    def __init__(self, servo_id: int, endian: Endian, count: int) -> None:
        self.servo_id = servo_id
        self.endian = endian
        self.memory = bytearray(256)
        self.pending: tuple[int, bytes] | None = None
        self.error = 0  # status byte sent with every reply
        self.poke(Register.GOAL_POSITION, count)
        self.poke(Register.PRESENT_POSITION, count)

    def poke(self, address: int, value: int) -> None:
        """Store a 2-byte value in the servo's byte order."""
        self.memory[address : address + 2] = encode_word(value, self.endian)

    def peek(self, address: int) -> int:
        """A 2-byte value of the memory table."""
        return decode_word(bytes(self.memory[address : address + 2]), self.endian)

    def store(self, address: int, data: bytes) -> None:
        """Write into the memory table; a new goal position is reached at once."""
        self.memory[address : address + len(data)] = data
        if address <= Register.GOAL_POSITION < address + len(data) - 1:
            self.poke(Register.PRESENT_POSITION, self.peek(Register.GOAL_POSITION))


class FakeSerialPort:
    """pyserial-like port: write() feeds the servos, read() returns their status packets."""

    def __init__(
        self,
        servo_ids: Iterable[int] = (1, 2, 3, 4, 5),
        endian: Endian = Endian.BIG,
        initial_count: int = 512,
        echo: bool = False,
    ) -> None:
        self.servos = {sid: FakeServo(sid, endian, initial_count) for sid in servo_ids}
        self.timeout = 0.01
        self.packets: list[bytes] = []  # every complete instruction packet received
        self.muted: set[int] = set()  # servos that never answer
        self.reply_filter: Callable[[bytes], bytes] | None = None  # applied to each reply
        self.noise_before_reply = b""
        self.echo = echo  # every written byte is read back before the reply (TX tied to RX)
        self.echo_filter: Callable[[bytes], bytes] | None = None  # applied to each write's echo
        self.late_arrival = False  # bytes land only when the host reads (past a reset)
        self.block_on_timeout = False  # a short read sleeps self.timeout first
        self.short_reads = 0  # reads that returned fewer bytes than asked (host timeouts)
        self._incoming = bytearray()
        self._in_flight = bytearray()  # sent to the host, not yet in its input buffer
        self._outgoing = bytearray()

    def write(self, data: bytes) -> int:
        """Receive bytes from the host (echoed first, if echo); complete packets are executed."""
        if self.echo:
            self._send_to_host(data if self.echo_filter is None else self.echo_filter(data))
        self._incoming += data
        while self._take_packet():
            pass
        return len(data)

    def read(self, size: int = 1) -> bytes:
        """Up to size bytes for the host (fewer means the host's read timed out)."""
        self._outgoing += self._in_flight
        self._in_flight.clear()
        out = bytes(self._outgoing[:size])
        del self._outgoing[:size]
        if len(out) < size:
            self.short_reads += 1
            if self.block_on_timeout:
                time.sleep(self.timeout)
        return out

    def reset_input_buffer(self) -> None:
        """Drop the bytes the host has received and not read (not those still in flight)."""
        self._outgoing.clear()

    @property
    def in_waiting(self) -> int:
        """Bytes for the host not read yet, in flight included."""
        return len(self._outgoing) + len(self._in_flight)

    def position(self, servo_id: int) -> int:
        """A servo's present position, in counts."""
        return self.servos[servo_id].peek(Register.PRESENT_POSITION)

    def _take_packet(self) -> bool:
        start = self._incoming.find(HEADER)
        if start < 0:
            del self._incoming[:-1]
            return False
        del self._incoming[:start]
        if len(self._incoming) < 4 or len(self._incoming) < 4 + self._incoming[3]:
            return False
        packet = bytes(self._incoming[: 4 + self._incoming[3]])
        del self._incoming[: len(packet)]
        if packet[-1] == checksum(packet[2:-1]):
            self.packets.append(packet)
            self._execute(packet[2], packet[4], packet[5:-1])
        return True

    def _execute(self, servo_id: int, instruction: int, params: bytes) -> None:
        if instruction == Instruction.SYNC_WRITE:
            self._sync_write(params)
            return
        targets = list(self.servos.values()) if servo_id == BROADCAST_ID else []
        if servo_id in self.servos:
            targets = [self.servos[servo_id]]
        for servo in targets:
            reply = self._apply(servo, instruction, params)
            if reply is not None and (servo_id != BROADCAST_ID or instruction == Instruction.PING):
                self._answer(servo, reply)

    def _apply(self, servo: FakeServo, instruction: int, params: bytes) -> bytes | None:
        """Execute one instruction on one servo; returns the reply parameters (None: no reply)."""
        if instruction == Instruction.PING:
            return b""
        if instruction == Instruction.READ and len(params) == 2:
            return bytes(servo.memory[params[0] : params[0] + params[1]])
        if instruction == Instruction.WRITE and params:
            servo.store(params[0], params[1:])
            return b""
        if instruction == Instruction.REG_WRITE and params:
            servo.pending = (params[0], params[1:])
            return b""
        if instruction == Instruction.ACTION:
            if servo.pending is not None:
                servo.store(*servo.pending)
                servo.pending = None
            return b""
        return None

    def _sync_write(self, params: bytes) -> None:
        address, length = params[0], params[1]
        body = params[2:]
        for i in range(0, len(body) - length, length + 1):
            servo = self.servos.get(body[i])
            if servo is not None:
                servo.store(address, body[i + 1 : i + 1 + length])

    def _answer(self, servo: FakeServo, params: bytes) -> None:
        if servo.servo_id in self.muted:
            return
        body = bytes([servo.servo_id, len(params) + 2, servo.error]) + params
        reply = HEADER + body + bytes([checksum(body)])
        if self.reply_filter is not None:
            reply = self.reply_filter(reply)
        self._send_to_host(self.noise_before_reply + reply)

    def _send_to_host(self, data: bytes) -> None:
        if self.late_arrival:
            self._in_flight += data
        else:
            self._outgoing += data
