"""Servo switch card frames: pure encoders and a stream decoder, no I/O.

Pololu Maestro, compact protocol (Maestro manual, "Serial Servo Commands"):
    Set Target    0x84, channel, target & 0x7F, (target >> 7) & 0x7F
                  target in quarter-microseconds (1500 us -> 6000 -> 84 00 70 2E)
    Get Position  0x90, channel  -> reply of two bytes, low then high; a servo channel answers its
                  target in quarter-microseconds, an input channel 0-1023 (digital: 0 or 1023)
Mini SSC II:
    0xFF, channel (0-254), position (0-254); 127 is neutral. The pulse a position stands for is a
    setting of the card: here neutral_us + (position - 127) / 127 * range_us.
A Maestro takes both protocols on one line, so the decoder reads both.
"""

from __future__ import annotations

from dataclasses import dataclass

from vessel.errors import InputError

MAESTRO_SET_TARGET = 0x84
MAESTRO_GET_POSITION = 0x90
MINISSC_SYNC = 0xFF
MAESTRO_CHANNELS = 24
MAESTRO_TARGET_MAX = 0x3FFF  # 14 bits of quarter-microseconds
MINISSC_MAX = 254
MINISSC_NEUTRAL = 127


class FrameError(InputError):
    """A frame that cannot be encoded (channel or value out of range)."""


def maestro_set_target(channel: int, pulse_us: float) -> bytes:
    """Set Target for `channel` to `pulse_us` (rounded to the card's quarter-microsecond)."""
    if not 0 <= channel < MAESTRO_CHANNELS:
        raise FrameError(f"Maestro channel {channel} is outside 0-{MAESTRO_CHANNELS - 1}")
    target = round(pulse_us * 4.0)
    if not 0 <= target <= MAESTRO_TARGET_MAX:
        raise FrameError(f"pulse {pulse_us:g} us does not fit a Maestro target (0-{MAESTRO_TARGET_MAX / 4:g} us)")
    return bytes((MAESTRO_SET_TARGET, channel, target & 0x7F, (target >> 7) & 0x7F))


def maestro_get_position(channel: int) -> bytes:
    if not 0 <= channel < MAESTRO_CHANNELS:
        raise FrameError(f"Maestro channel {channel} is outside 0-{MAESTRO_CHANNELS - 1}")
    return bytes((MAESTRO_GET_POSITION, channel))


def maestro_position_reply(value: int) -> bytes:
    """The card's two-byte answer to Get Position (what the emulator sends)."""
    return bytes((value & 0xFF, (value >> 8) & 0xFF))


def parse_position_reply(data: bytes) -> int:
    if len(data) != 2:
        raise FrameError(f"a Get Position reply has 2 bytes, got {len(data)}")
    return data[0] | (data[1] << 8)


def minissc_position(pulse_us: float, neutral_us: float, range_us: float) -> int:
    """The Mini SSC II position (0-254) nearest to `pulse_us`, clamped to the card's range."""
    position = round(MINISSC_NEUTRAL + (pulse_us - neutral_us) / range_us * MINISSC_NEUTRAL)
    return min(max(position, 0), MINISSC_MAX)


def minissc_pulse_us(position: int, neutral_us: float, range_us: float) -> float:
    return neutral_us + (position - MINISSC_NEUTRAL) / MINISSC_NEUTRAL * range_us


def minissc_frame(channel: int, position: int) -> bytes:
    if not 0 <= channel <= MINISSC_MAX:
        raise FrameError(f"Mini SSC channel {channel} is outside 0-{MINISSC_MAX}")
    if not 0 <= position <= MINISSC_MAX:
        raise FrameError(f"Mini SSC position {position} is outside 0-{MINISSC_MAX}")
    return bytes((MINISSC_SYNC, channel, position))


@dataclass(frozen=True, slots=True)
class SetTarget:
    channel: int
    quarter_us: int

    @property
    def pulse_us(self) -> float:
        return self.quarter_us / 4.0


@dataclass(frozen=True, slots=True)
class GetPosition:
    channel: int


@dataclass(frozen=True, slots=True)
class MiniSsc:
    channel: int
    position: int


Frame = SetTarget | GetPosition | MiniSsc


class FrameDecoder:
    """Splits a byte stream into frames; bytes that belong to no frame are counted in `skipped`.

    A Maestro command byte has its top bit set and its data bytes do not: a command byte in the
    middle of a frame abandons the partial frame. Mini SSC data bytes may be anything but 0xFF."""

    def __init__(self) -> None:
        self._partial: list[int] = []
        self.skipped = 0

    def feed(self, data: bytes) -> list[Frame]:
        frames: list[Frame] = []
        for byte in data:
            p = self._partial
            if p and p[0] == MINISSC_SYNC:
                if byte == MINISSC_SYNC:  # resynchronise on the newest sync byte
                    self.skipped += len(p)
                    self._partial = [byte]
                    continue
                p.append(byte)
                if len(p) == 3:
                    frames.append(MiniSsc(p[1], p[2]))
                    self._partial = []
                continue
            if byte & 0x80:
                self.skipped += len(p)
                self._partial = [byte] if byte in (MAESTRO_SET_TARGET, MAESTRO_GET_POSITION, MINISSC_SYNC) else []
                if not self._partial:
                    self.skipped += 1
                continue
            if not p:
                self.skipped += 1
                continue
            p.append(byte)
            if p[0] == MAESTRO_GET_POSITION and len(p) == 2:
                frames.append(GetPosition(p[1]))
                self._partial = []
            elif p[0] == MAESTRO_SET_TARGET and len(p) == 4:
                frames.append(SetTarget(p[1], p[2] | (p[3] << 7)))
                self._partial = []
        return frames
