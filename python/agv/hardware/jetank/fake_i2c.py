"""A fake I2C bus with a PCA9685 behind it, answering the smbus2 calls the motor driver makes.

It keeps the chip's 256 registers (NXP PCA9685 data sheet, rev. 4, section 7.3: MODE1 powers up
as 0x11, asleep with ALLCALL), records every byte written as (address, register, value), and
answers a read with the register's value. Addresses with no chip behind them raise OSError 121
(Remote I/O error), as a real bus does when nothing acknowledges.
"""

from __future__ import annotations

import errno

from agv.hardware.jetank.pca9685 import LED0_ON_L, MODE1, PWM_STEPS

MODE1_POWER_ON = 0x11  # SLEEP | ALLCALL


class FakeI2CBus:
    """smbus2.SMBus-like: PCA9685 register files at the given addresses, nothing elsewhere."""

    def __init__(self, addresses: tuple[int, ...] = (0x60,)) -> None:
        self.chips = {address: bytearray(256) for address in addresses}
        for registers in self.chips.values():
            registers[MODE1] = MODE1_POWER_ON
        self.writes: list[tuple[int, int, int]] = []
        self.closed = False

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None:
        """Store one byte in the addressed chip's register (OSError when no chip answers)."""
        if not 0 <= value <= 0xFF:
            raise ValueError(f"byte {value} out of range for register {register:#04x}")
        self._chip(i2c_addr)[register] = value
        self.writes.append((i2c_addr, register, value))

    def read_byte_data(self, i2c_addr: int, register: int) -> int:
        """One register of the addressed chip (OSError when no chip answers)."""
        return self._chip(i2c_addr)[register]

    def close(self) -> None:
        """smbus2.SMBus.close."""
        self.closed = True

    def duty(self, i2c_addr: int, channel: int) -> float:
        """A channel's duty cycle in [0, 1] from its ON/OFF registers (full-on/off bits too)."""
        registers = self._chip(i2c_addr)
        base = LED0_ON_L + 4 * channel
        on = registers[base] | registers[base + 1] << 8
        off = registers[base + 2] | registers[base + 3] << 8
        if off & 0x1000:
            return 0.0
        if on & 0x1000:
            return 1.0
        return ((off - on) % PWM_STEPS) / (PWM_STEPS - 1)

    def _chip(self, i2c_addr: int) -> bytearray:
        if i2c_addr not in self.chips:
            raise OSError(errno.EREMOTEIO, "Remote I/O error")
        return self.chips[i2c_addr]
