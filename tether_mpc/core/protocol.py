# Copyright 2026 The tether_mpc authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The serial line protocol between the nodes and the two boards (version 1, ``TM1``).

Every line is ASCII: ``TM1,<seq>,<VERB>[,<field>...]*<XX>`` and a newline, where ``<seq>`` is
a counter (0..65535, at most five decimal digits) the sender increments, and ``<XX>`` is the
XOR of every byte before the ``*``, as two upper-case hex digits (NMEA style). A line longer
than :data:`MAX_LINE` bytes, a checksum that is wrong or not two upper-case hex digits, another
version, a sequence number out of range or a field that does not parse is refused with
:class:`ProtocolError`, whose message says which. The nodes and the emulator's boards share
this one parser. See ``docs/serial_protocol.md``.
"""

from dataclasses import dataclass
import re

VERSION = 'TM1'
MAX_LINE = 120  # bytes, newline excluded
MAX_SEQ = 65535  # the sequence number wraps to 0 after this
_HEX_DIGITS = frozenset('0123456789ABCDEF')  # upper case only, as the spec says
# What a number field may be (the firmware's parser takes exactly these): no blanks, no
# underscores, no hex, unlike Python's float() and int().
_FLOAT = re.compile(r'[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|'
                    r'(?i:inf|infinity|nan))')
_INTEGER = re.compile(r'[+-]?[0-9]+')


class ProtocolError(ValueError):
    """A line that is not a valid protocol line; the message says what is wrong."""


@dataclass(frozen=True)
class Message:
    """One decoded line."""

    seq: int
    verb: str
    fields: tuple


def checksum(body):
    """Return the XOR of the bytes of ``body`` (str or bytes)."""
    data = body.encode('ascii') if isinstance(body, str) else body
    value = 0
    for byte in data:
        value ^= byte
    return value


def _text(value):
    return f'{value:.6g}' if isinstance(value, float) else str(value)


def encode(seq, verb, *fields):
    """Return the line (bytes, newline included) for a message."""
    body = ','.join([VERSION, str(int(seq) % (MAX_SEQ + 1)), verb] + [_text(f) for f in fields])
    line = f'{body}*{checksum(body):02X}\n'.encode('ascii')
    if len(line) - 1 > MAX_LINE:
        raise ProtocolError(f'line too long ({len(line) - 1} bytes, at most {MAX_LINE})')
    return line


def decode(line):
    """
    Decode one line (with or without its newline).

    Raises
    ------
    ProtocolError
        Not ASCII, too long, no checksum, a checksum that is wrong or not upper-case hex,
        another version, a sequence number that is not 0..65535.

    """
    data = line.rstrip(b'\r\n') if isinstance(line, bytes) else line.rstrip('\r\n').encode()
    if len(data) > MAX_LINE:
        raise ProtocolError(f'line too long ({len(data)} bytes)')
    try:
        text = data.decode('ascii')
    except UnicodeDecodeError:
        raise ProtocolError('garbled line (not ASCII)') from None
    body, star, given = text.rpartition('*')
    if not star or len(given) != 2:
        raise ProtocolError(f'truncated or garbled line (no checksum): {text[:40]!r}')
    if not set(given) <= _HEX_DIGITS:  # int(, 16) would also take 'ab', '+1', ' 1'
        raise ProtocolError(f'garbled checksum {given!r} (two upper-case hex digits)')
    expected = int(given, 16)
    if checksum(body) != expected:
        raise ProtocolError(f'bad checksum {given} (computed {checksum(body):02X})')
    parts = body.split(',')
    if parts[0] != VERSION:
        raise ProtocolError(f'protocol version {parts[0]!r}, this side speaks {VERSION}')
    if len(parts) < 3 or not parts[1].isdigit() or not parts[2]:
        raise ProtocolError(f'malformed line {body[:40]!r}: expected TM1,<seq>,<VERB>,...')
    if len(parts[1]) > len(str(MAX_SEQ)) or int(parts[1]) > MAX_SEQ:
        raise ProtocolError(f'sequence number {parts[1][:12]} out of range 0..{MAX_SEQ}')
    return Message(int(parts[1]), parts[2], tuple(parts[3:]))


def numbers(message, count, kind=float):
    """
    Return ``count`` fields of ``message`` as ``kind`` (float or int).

    A float field is ``[+-]digits[.digits][e[+-]digits]`` (or ``.digits``), ``inf``,
    ``infinity`` or ``nan``; an int field is ``[+-]digits``: what the firmware takes too.

    Raises
    ------
    ProtocolError
        Another number of fields, or a field that is not such a number.

    """
    if len(message.fields) != count:
        raise ProtocolError(f'{message.verb} needs {count} field(s), got {len(message.fields)}')
    pattern = _INTEGER if kind is int else _FLOAT
    if not all(pattern.fullmatch(field) for field in message.fields):
        raise ProtocolError(f'{message.verb}: field(s) {",".join(message.fields)[:40]} do not '
                            'parse')
    return [kind(field) for field in message.fields]


class LineSplitter:
    """Cuts a byte stream into lines; an overlong run without newline is dropped and reported."""

    def __init__(self):
        self._buffer = b''
        self.dropped = 0

    def feed(self, data):
        """Add received bytes; return the complete lines (without newlines)."""
        self._buffer += data
        *lines, self._buffer = self._buffer.split(b'\n')
        if len(self._buffer) > 2 * MAX_LINE:
            self._buffer = b''
            self.dropped += 1
        return [line for line in lines if line.strip()]


class Sequence:
    """The sender's line counter."""

    def __init__(self):
        self.value = 0

    def advance(self):
        """Return the next sequence number."""
        self.value = (self.value + 1) % (MAX_SEQ + 1)
        return self.value
